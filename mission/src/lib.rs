//! `t3-mission`: missions of the T³ flight stack (not filled yet).
//!
//! It will hold mission items with MISSION_ITEM_INT semantics and their validation, QGroundControl
//! `.plan` and `QGC WPL 110` files, the sans-IO mission transfer protocol (mission, fence, rally),
//! the executor (start/verify per item, injected `now`) and the geofence.
