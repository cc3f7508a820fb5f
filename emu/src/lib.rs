//! `t3-emu`: emulators of the T³'s serial devices on pseudo-terminals, and the [`rig::Rig`] that
//! drives them from the simulator, so the serial backend's real drivers fly a simulated vehicle.
//!
//! - [`pty`]: a pty pair behind a stable link (unplug and plug back);
//! - [`faults`]: corrupt bytes, garbage, split and merged frames, dropped replies, stalls;
//! - [`port`]: one device's port thread and shared state;
//! - [`devices`]: VN-100, DYNAMIXEL X bus, Pololu Maestro, u-blox, CRSF receiver;
//! - [`rig`]: the simulator in real time behind the devices, measuring the serial path's latency.

pub mod devices;
pub mod faults;

/// The SCHED_FIFO priority of the emulated devices' threads and of the rig's physics: above the
/// flight stack's ([`t3_hal::realtime::FLIGHT_PRIORITY`]), as real devices are independent of
/// the companion computer's load.
pub const DEVICE_PRIORITY: u8 = 70;
pub mod port;
pub mod pty;
pub mod rig;
