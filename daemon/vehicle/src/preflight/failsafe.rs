//! Not in a failsafe: no fault the monitor sees now would act in flight (a lost ground station
//! or a stale offboard stream are not reasons to stay on the ground).

use super::{Context, Refusal};
use crate::failsafe::Fault;

/// Passes when no flight-relevant fault is active.
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    let blocking = ctx.faults.iter().find(|f| {
        !matches!(
            f,
            Fault::GcsLink | Fault::Offboard | Fault::Rc | Fault::Geofence
        )
    });
    match blocking {
        Some(f) => Err(Refusal::new("failsafe", fault_reason(f))),
        None => Ok(()),
    }
}

fn fault_reason(f: Fault) -> &'static str {
    match f {
        Fault::BatteryLow | Fault::BatteryCritical | Fault::BatteryEmergency => {
            "in a failsafe: battery"
        }
        Fault::GnssLost | Fault::GnssDegraded => "in a failsafe: GNSS",
        Fault::ImuTgp | Fault::ImuFp => "in a failsafe: IMU",
        Fault::Servo => "in a failsafe: servos",
        Fault::MotorSaturation | Fault::MotorFailure => "in a failsafe: motors",
        Fault::Estimator => "in a failsafe: estimator",
        Fault::GcsLink | Fault::Offboard | Fault::Rc | Fault::Geofence => "in a failsafe",
    }
}
