//! The estimator has converged: attitude of both parts and position.

use super::{Context, Refusal};

/// Passes when the estimate is healthy.
pub fn check(ctx: &Context<'_>) -> Result<(), Refusal> {
    if ctx.estimate.healthy {
        Ok(())
    } else {
        Err(Refusal::new(
            "estimator",
            "estimator not ready (attitude or position not converged)",
        ))
    }
}
