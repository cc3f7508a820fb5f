//! Parameters that make sense together: the battery thresholds in order (low above critical
//! above emergency), as PX4 refuses inconsistent battery levels.

use super::{Context, Refusal};

/// Passes when the failsafe thresholds are consistent.
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    let [low, crit, emerg] = ctx.failsafe.battery_thresholds;
    if !(low > crit && crit > emerg) {
        return Err(Refusal::new(
            "params",
            "BAT_LOW_THR > BAT_CRIT_THR > BAT_EMERGEN_THR does not hold",
        ));
    }
    Ok(())
}
