//! `t3-log`: the T³ flight logs, sans-IO but for the files they write (no tokio, no mavlink).
//!
//! - [`ulog`]: a ULog writer and reader (PX4's format, so PX4's tools read the logs);
//! - [`flight_log`]: the flight-log topics, the logger thread behind a bounded queue, the files
//!   and their rotation, [`flight_log::log_sample`] (one tick of a
//!   [`t3_vehicle::flight_loop::FlightLoop`]);
//! - [`replay`]: a log's recorded core inputs fed back through a [`t3_core::FlightCore`] built
//!   from the recorded vehicle (`t3d replay`).

pub mod flight_log;
pub mod replay;
pub mod ulog;
