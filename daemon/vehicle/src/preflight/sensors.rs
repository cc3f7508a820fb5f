//! Sensors present and delivering: both IMUs, the magnetometer, the barometer.

use super::{Context, Refusal};

/// Passes when every sensor the estimators use has delivered within its timeout.
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    let s = ctx.sensors;
    let missing = if !s.imu {
        Some("an IMU is not delivering")
    } else if !s.mag {
        Some("the magnetometer is not delivering")
    } else if !s.baro {
        Some("the barometer is not delivering")
    } else {
        None
    };
    missing.map_or(Ok(()), |r| Err(Refusal::new("sensors", r)))
}
