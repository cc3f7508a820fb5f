//! GNSS for the modes that need a position (everything but the stick modes without position
//! hold): a 3-D fix, delivering, within COM_POS_FS_EPH.

use super::{Context, Refusal};
use crate::commander::FlightMode;
use t3_hal::types::FixType;

/// Passes when the mode needs no position, or the fix is good.
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    if matches!(
        ctx.mode,
        FlightMode::Manual | FlightMode::Stabilized | FlightMode::Altitude
    ) {
        return Ok(());
    }
    let Some(g) = ctx.gnss.filter(|_| ctx.sensors.gnss) else {
        return Err(Refusal::new(
            "gnss",
            "no GNSS fix (the mode needs a position)",
        ));
    };
    if matches!(g.fix, FixType::None | FixType::Fix2d) {
        return Err(Refusal::new("gnss", "no 3-D GNSS fix"));
    }
    let eph = ctx.failsafe.gnss_eph;
    if g.h_acc.is_nan() || g.h_acc > eph {
        return Err(Refusal::new("gnss", "GNSS accuracy too low").with(g.h_acc, eph, " m"));
    }
    Ok(())
}
