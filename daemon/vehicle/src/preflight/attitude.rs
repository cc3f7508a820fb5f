//! Level enough to take off: the fuselage, on the ground, tilted less than the steepest slope a
//! T³ takes off from (the paper's 15° slope, with margin).

use super::{Context, Refusal};

/// Largest fuselage tilt on the ground, degrees.
pub const MAX_TILT_DEG: f64 = 30.0;

/// Passes when the estimated fuselage tilt is within [`MAX_TILT_DEG`].
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    let (r, p, _) = ctx.estimate.q_fp.euler_angles();
    let tilt = (r.cos() * p.cos()).clamp(-1.0, 1.0).acos().to_degrees();
    if tilt <= MAX_TILT_DEG {
        Ok(())
    } else {
        Err(Refusal::new("attitude", "not level enough").with(tilt, MAX_TILT_DEG, "°"))
    }
}
