//! The vehicle and its mission inside the geofence.

use super::{Context, Refusal};

/// Passes when the vehicle is inside the fence and so is every positional mission item.
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    let c = ctx.commander;
    if !c.fence_allows(&ctx.estimate.position) {
        return Err(Refusal::new("mission", "outside the geofence"));
    }
    if let Some(i) = c.mission_outside_fence() {
        return Err(Refusal::new("mission", "is outside the geofence").item("mission item", i));
    }
    Ok(())
}
