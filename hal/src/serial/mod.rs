//! The serial backend: one sans-IO codec per device protocol (encode; a streaming decoder that
//! resynchronises after garbage and counts what it skipped), tested against the manufacturers'
//! vectors.
//!
//! | role | device | module |
//! |---|---|---|
//! | linkage servos | DYNAMIXEL X series, Protocol 2.0 | [`dxl`] |
//! | ESCs, battery voltage | Pololu Maestro, compact protocol | [`maestro`] |
//! | IMUs (both parts), baro, mag | VectorNav VN-100 binary output | [`vn`] |
//! | GNSS | u-blox UBX NAV-PVT | [`ubx`] |
//! | RC | CRSF (ExpressLRS) | [`crsf`] |
//!
//! [`driver`] runs each codec in a tokio task on its port and gives the flight thread a
//! [`SerialHal`]; [`health`] counts what every driver sees.

pub mod crsf;
pub mod driver;
pub mod dxl;
pub mod health;
pub mod maestro;
pub mod ubx;
pub mod vn;

pub use driver::SerialHal;
