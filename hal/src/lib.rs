//! `t3-hal`: the hardware abstraction layer of the T³ flight stack.
//!
//! Module map:
//! - [`types`]: timestamped samples (IMU of each part, GNSS, baro, mag, servo feedback, battery,
//!   RC) and actuator commands (four normalised motors, two servos by angle or torque, an explicit
//!   disarmed state);
//! - [`failure`]: a failure to inject (MAV_CMD_INJECT_FAILURE), which only the simulator does;
//! - [`geo`]: WGS-84 geodetic positions and the local tangent-plane projection;
//! - [`device`]: narrow device traits (IMU, GNSS, servo bus, motor output, battery, RC), null
//!   devices for absent hardware, and [`device::DeviceHal`], which paces ticks on the IMU;
//! - `serial` (feature `serial`): the serial backend's device protocols and drivers;
//! - `sim` (feature `sim`): `sim::SimHal`, the lockstep backend over `t3-sim`;
//! - [`realtime`]: SCHED_FIFO for the threads that fly.
//!
//! **The HAL owns the clock.** [`Hal::wait_tick`] waits for the next IMU-paced tick on hardware
//! and *steps the physics* in simulation; the [`Tick`] it returns carries `now` and
//! every sample that arrived since the previous tick. Nothing outside the HAL reads a wall clock,
//! so a flight core driven through this trait is deterministic and runs faster than real time in
//! simulation.
//!
//! ```
//! use t3_hal::{Hal, sim::{SimHal, SimHalConfig}, types::ActuatorCommand};
//! let mut hal = SimHal::new(&t3_config::Vehicle::default(), SimHalConfig::default()).unwrap();
//! let tick = hal.wait_tick().unwrap();            // 2 ms of physics at the default 500 Hz core rate
//! assert_eq!(tick.now.as_micros(), 2000);
//! assert!(tick.imu_fp.is_some());
//! hal.write_actuators(&ActuatorCommand::Disarmed).unwrap();
//! ```

pub mod device;
pub mod failure;
pub mod geo;
pub mod realtime;
#[cfg(feature = "serial")]
pub mod serial;
#[cfg(feature = "sim")]
pub mod sim;
pub mod types;

use types::{ActuatorCommand, Tick, Timestamp};

/// Why the HAL could not deliver a tick or take a command.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HalError {
    /// The primary IMU delivered nothing within its timeout: no tick can be paced.
    #[error("no sample from the primary IMU within {timeout_ms} ms")]
    ImuTimeout {
        /// How long the HAL waited, ms.
        timeout_ms: u64,
    },
    /// The simulator refused to step.
    #[error("simulator: {0}")]
    Sim(#[from] t3_sim::world::SimError),
    /// A device failed.
    #[error("{device}: {reason}")]
    Device {
        /// Which device.
        device: &'static str,
        /// What happened.
        reason: String,
    },
    /// A configuration value is out of its domain.
    #[error("HAL configuration: {0}")]
    Config(String),
}

/// The hardware as the flight core sees it.
pub trait Hal {
    /// Waits for the next tick and returns the samples that arrived since the previous one.
    /// On hardware this blocks on the primary IMU; in simulation it steps the physics.
    fn wait_tick(&mut self) -> Result<Tick, HalError>;

    /// Sends actuator commands; they act from now until the next call.
    fn write_actuators(&mut self, command: &ActuatorCommand) -> Result<(), HalError>;

    /// The time of the last tick.
    fn now(&self) -> Timestamp;

    /// Ticks that missed their deadline so far (0 where the backend cannot tell).
    fn late_ticks(&self) -> u64 {
        0
    }

    /// The work between the ticks — from one tick's return to the next wait — as far as the
    /// backend measures it (the simulator's pacing does; zero elsewhere).
    fn tick_work(&self) -> TickWork {
        TickWork::default()
    }

    /// The state of each device (none where the backend has no devices, as the simulator).
    fn devices(&self) -> Vec<DeviceStatus> {
        Vec::new()
    }

    /// In simulation, the truth after the last tick (flight logs record it); `None` on hardware.
    fn truth(&self) -> Option<TruthSample> {
        None
    }

    /// Breaks what `failure` says from the next tick on (or mends it: [`FailureKind::Ok`]),
    /// returning what to tell the operator. Only the simulator does; real devices refuse.
    ///
    /// [`FailureKind::Ok`]: failure::FailureKind::Ok
    fn inject_failure(
        &mut self,
        failure: failure::Failure,
    ) -> Result<&'static str, failure::FailureRefused> {
        let _ = failure;
        Err(failure::FailureRefused::NotSimulated)
    }
}

/// The simulator's truth of a tick, as flight logs record it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSample {
    /// FP position, local NED of the simulator, m.
    pub fp_position: [f64; 3],
    /// FP attitude quaternion (w, x, y, z).
    pub q_fp: [f64; 4],
    /// TGP attitude quaternion (w, x, y, z).
    pub q_tgp: [f64; 4],
    /// Joint angles (roll, pitch), rad.
    pub joint: [f64; 2],
}

/// One device's state, as a backend reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceStatus {
    /// Its role (`imu_tgp`, `servos`, `motors`, `gnss`, `rc`, …).
    pub name: &'static str,
    /// It answered its probe and is configured (and its port is open).
    pub ready: bool,
    /// Times its port was reopened.
    pub reconnects: u64,
    /// Corrupt frames and skipped garbage.
    pub corrupt: u64,
    /// Replies that did not come in time.
    pub timeouts: u64,
    /// The last error, if any.
    pub last_error: Option<String>,
}

/// How long the software took per tick, in the flight thread's own CPU time, measured by the
/// backend: what a late tick is made of when it is the software's fault, not the host's (a
/// descheduled thread, a virtual machine's stolen time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TickWork {
    /// Ticks whose own work (the flight software's, and the simulator's step) took longer than
    /// the tick period.
    pub overruns: u64,
    /// The longest, µs.
    pub max_us: u64,
}
