//! The joint at its centre and the servos answering: the servos hold it centred while disarmed,
//! so an off-centre joint is a servo that does not hold (or a linkage that slipped).

use super::{Context, Refusal};

/// Largest joint angle at arming, degrees.
pub const MAX_JOINT_DEG: f64 = 5.0;
/// Servo feedback older than this is a servo that does not answer, s.
pub const MAX_FEEDBACK_AGE: f64 = 0.5;

/// Passes when servo feedback is fresh and both joint angles are near zero.
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    if ctx.servo_age.is_nan() || ctx.servo_age > MAX_FEEDBACK_AGE {
        return Err(Refusal::new(
            "joint",
            "servos not responding (no position feedback)",
        ));
    }
    let j = ctx.estimate.joint;
    let worst = j[0].abs().max(j[1].abs()).to_degrees();
    if worst > MAX_JOINT_DEG {
        return Err(Refusal::new("joint", "joint not at its centre").with(
            worst,
            MAX_JOINT_DEG,
            "°",
        ));
    }
    Ok(())
}
