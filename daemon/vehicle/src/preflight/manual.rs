//! Stick input for the stick modes (Manual, Stabilized, Altitude): arming there without sticks
//! would leave the throttle at whatever it last was.

use super::{Context, Refusal};
use crate::commander::FlightMode;

/// Passes when the mode needs no sticks, or they are coming.
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    let stick_mode = matches!(
        ctx.mode,
        FlightMode::Manual | FlightMode::Stabilized | FlightMode::Altitude
    );
    if stick_mode && !ctx.commander.has_manual_input() {
        return Err(Refusal::new("manual", "no manual control input"));
    }
    Ok(())
}
