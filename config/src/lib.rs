//! Typed configuration of the T³ flight stack.
//!
//! It holds the **vehicle description** ([`Vehicle`]): masses, inertias and joint offsets of the
//! thrust generation part (TGP) and the fuselage part (FP), the rotors, the universal joint, the
//! servo linkage and servos, the landing gear, aerodynamics, battery and sensors; and the
//! **daemon's settings** ([`DaemonSettings`], `t3d --config FILE`): links, HAL backend, identity,
//! home, the vehicle and the parameters at start, over `default_daemon.toml`.
//!
//! A vehicle is loaded from TOML **over an embedded default** ([`Vehicle::default`], the file
//! `default_vehicle.toml` in this crate, where every key is documented): a user file may hold any
//! subset of keys. Unknown keys, wrong types and non-physical values are refused with a
//! [`ConfigError`] that names the file, the key and the reason — never a panic.
//!
//! ```
//! use t3_config::Vehicle;
//! let v = Vehicle::from_toml_str("[fp]\nmass = 1.5\n", "inline.toml").unwrap();
//! assert_eq!(v.fp.mass, 1.5);
//! assert_eq!(v.tgp.mass, 1.0); // from the default
//! assert!(Vehicle::from_toml_str("[fp]\nmass = -1\n", "bad.toml").is_err());
//! ```
//!
//! Conventions (`shared/T3-MODEL.md`): NED world, FRD bodies, ZYX Euler angles, SI units inside;
//! degrees only in keys whose name ends in `_deg`.

pub mod daemon;
mod error;
mod overlay;
mod validate;
mod vehicle;

pub use daemon::DaemonSettings;
pub use error::ConfigError;
pub use vehicle::*;
