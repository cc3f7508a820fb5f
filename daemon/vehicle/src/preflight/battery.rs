//! Battery: not below the low threshold (BAT_LOW_THR). A vehicle without a battery monitor
//! (no sample yet) passes: the failsafe cannot act on what it cannot see, and says so at arming.

use super::{Context, Refusal};

/// Passes when the remaining charge is unknown or above BAT_LOW_THR.
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    let r = ctx.battery_remaining;
    let low = ctx.failsafe.battery_thresholds[0];
    if r.is_finite() && r < low {
        return Err(Refusal::new("battery", "battery low").with(r * 100.0, low * 100.0, " %"));
    }
    Ok(())
}
