//! `t3-mission`: missions of the T³ flight stack.
//!
//! - [`item`]: mission items with MISSION_ITEM_INT semantics (commands and frames as their MAVLink
//!   numbers) and their validation, one clear error per item;
//! - [`transfer`]: the vehicle side of the MAVLink mission protocol for the mission, fence and
//!   rally lists, sans-IO;
//! - [`executor`]: steps through a mission (start, verify, advance) with time injected.
//!
//! - [`plan`]: QGroundControl `.plan` files and `QGC WPL 110`, read and written.
//!
//! - [`fence`]: the geofence (inclusion and exclusion polygons and circles).

pub mod executor;
pub mod fence;
pub mod item;
pub mod plan;
pub mod transfer;

pub use executor::{Context, Executor, Nav, Progress, VehicleState};
pub use fence::Fence;
pub use item::{ItemError, MissionItem, MissionType, cmd, frame, validate, validate_item};
pub use plan::{Criteria, Plan, PlanError};
pub use transfer::{MissionServer, Outgoing, Partner, TransferResult};
