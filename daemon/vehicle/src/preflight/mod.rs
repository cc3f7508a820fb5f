//! Pre-arm checks, one per file (as PX4's `HealthAndArmingChecks`): each looks at a
//! [`Context`] — what the flight loop knows before arming — and passes or refuses with a
//! [`Refusal`] that says why. [`run`] goes through them in order and returns the first refusal;
//! the flight loop turns it into COMMAND_ACK DENIED and a STATUSTEXT, and keeps the SYS_STATUS
//! pre-arm bit at [`passes`]. Nothing here allocates: a refusal is formatted only when it is
//! shown.

mod attitude;
mod battery;
mod estimator;
mod failsafe;
mod gnss;
mod joint;
mod manual;
mod mission;
mod params;
mod sensors;

use crate::commander::{Commander, FlightMode};
use crate::failsafe::{FailsafeParams, FaultSet};
use crate::status::SensorHealth;
use t3_core::Estimate;

/// What the checks look at.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    /// The mode it would arm in.
    pub mode: FlightMode,
    /// The state estimate.
    pub estimate: &'a Estimate,
    /// Which sensors deliver.
    pub sensors: SensorHealth,
    /// The last GNSS fix.
    pub gnss: Option<&'a t3_hal::types::GnssSample>,
    /// Estimated remaining battery charge, fraction (NaN: no battery monitor).
    pub battery_remaining: f64,
    /// Seconds since the last servo feedback (infinite: none yet).
    pub servo_age: f64,
    /// The failsafe monitor's active faults.
    pub faults: FaultSet,
    /// The failsafe thresholds.
    pub failsafe: &'a FailsafeParams,
    /// The commander (mission, fence, manual input).
    pub commander: &'a Commander,
}

/// Why arming is refused: a reason, and optionally the value against its limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refusal {
    /// The check that refused.
    pub check: &'static str,
    /// What is wrong.
    pub reason: &'static str,
    /// The value, the limit, and their unit.
    pub value: Option<(f64, f64, &'static str)>,
}

impl Refusal {
    fn new(check: &'static str, reason: &'static str) -> Self {
        Self {
            check,
            reason,
            value: None,
        }
    }
    fn with(mut self, value: f64, limit: f64, unit: &'static str) -> Self {
        self.value = Some((value, limit, unit));
        self
    }
    /// About the `index`-th of `what` ("mission item"): the reason follows it.
    fn item(mut self, what: &'static str, index: usize) -> Self {
        self.value = Some((index as f64, f64::NAN, what));
        self
    }
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some((v, l, u)) = self.value
            && l.is_nan()
        {
            // An item: "mission item 3 is outside the geofence".
            return write!(f, "Arming denied: {u} {v:.0} {}", self.reason);
        }
        write!(f, "Arming denied: {}", self.reason)?;
        if let Some((v, l, u)) = self.value {
            write!(f, " ({v:.1}{u}, limit {l:.1}{u})")?;
        }
        Ok(())
    }
}

/// A check: passes, or refuses.
pub type Check = fn(&Context<'_>) -> Result<(), Refusal>;

/// Every check, in the order they are reported.
pub const CHECKS: [(&str, Check); 10] = [
    ("sensors", sensors::check),
    ("estimator", estimator::check),
    ("attitude", attitude::check),
    ("joint", joint::check),
    ("battery", battery::check),
    ("gnss", gnss::check),
    ("mission", mission::check),
    ("manual", manual::check),
    ("params", params::check),
    ("failsafe", failsafe::check),
];

/// The first refusal, if any.
pub fn run(ctx: &Context<'_>) -> Result<(), Refusal> {
    CHECKS.iter().try_for_each(|(_, c)| c(ctx))
}

/// Do all checks pass?
pub fn passes(ctx: &Context<'_>) -> bool {
    run(ctx).is_ok()
}
