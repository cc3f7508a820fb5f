//! The vehicle's state as the flight loop publishes it: [`Snapshot`] (after each tick, for
//! telemetry and the flight log), the sensors' health, operator notes. Data only: the flight
//! thread that publishes it is in `t3_daemon::runtime`, the loop that fills it in
//! [`crate::flight_loop`].

use t3_hal::geo::{GeoPoint, LocalFrame};

use crate::commander::{FlightMode, MissionStatus};
use t3_core::{Estimate, FlightCore, FuselageMode, ServoMode};

/// The vehicle's state after a tick, for telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// Time since start, s.
    pub t: f64,
    /// Armed.
    pub armed: bool,
    /// Flight mode.
    pub mode: FlightMode,
    /// On the ground.
    pub landed: bool,
    /// The estimate.
    pub estimate: Estimate,
    /// The local frame's origin (the first GNSS fix), once known.
    pub origin: Option<GeoPoint>,
    /// The arming position, geodetic.
    pub home: Option<GeoPoint>,
    /// Battery voltage, V (NaN when unknown).
    pub battery_v: f64,
    /// Battery current, A (NaN when unknown).
    pub battery_a: f64,
    /// Estimated remaining charge, fraction (NaN when unknown): the failsafe monitor's.
    pub battery_remaining: f64,
    /// Charge drawn since the start, mAh (NaN when unknown).
    pub battery_drawn_mah: f64,
    /// The battery's warning level: 0 none, 1 low, 2 critical, 3 emergency (the thresholds
    /// BAT_LOW_THR, BAT_CRIT_THR, BAT_EMERGEN_THR crossed).
    pub battery_warning: u8,
    /// Where the vehicle is in its flight (on the ground, taking off, flying, landing).
    pub phase: crate::commander::FlightPhase,
    /// The orbit in progress (ORBIT_EXECUTION_STATUS), if it orbits.
    pub orbit: Option<crate::commander::OrbitStatus>,
    /// The failsafe monitor's decision of the tick (the console's `failsafe status`).
    pub failsafe: crate::failsafe::Decision,
    /// The last GNSS fix.
    pub gnss: Option<t3_hal::types::GnssSample>,
    /// Collective thrust asked for, as a fraction of the maximum.
    pub throttle: f64,
    /// Sensor health: a sample arrived recently (IMUs, magnetometer, barometer, GNSS).
    pub sensors: SensorHealth,
    /// The pre-arm checks pass (or it is armed): SYS_STATUS's pre-arm bit.
    pub prearm_ok: bool,
    /// Ticks that missed their deadline so far.
    pub late_ticks: u64,
    /// The software's own work per tick, as the backend measures it: ticks over the period, and
    /// the longest, µs (a late tick without an overrun was the host's: a descheduled thread).
    pub tick_work: t3_hal::TickWork,
    /// The mission's progress.
    pub mission: MissionStatus,
    /// The commander's recent events (a counter and the last texts), for STATUSTEXT.
    pub events: crate::commander::Events,
    /// What the fuselage does.
    pub fuselage: FuselageMode,
    /// The actuator command of the tick.
    pub actuators: t3_hal::types::ActuatorCommand,
    /// The last fuselage IMU sample.
    pub imu_fp: Option<t3_hal::types::ImuSample>,
    /// The last thrust-part IMU sample (the gyro calibration's).
    pub imu_tgp: Option<t3_hal::types::ImuSample>,
    /// The last barometer sample.
    pub baro: Option<t3_hal::types::BaroSample>,
    /// The last magnetometer sample.
    pub mag: Option<t3_hal::types::MagSample>,
    /// A ground station is heard (`None`: none has been yet).
    pub gcs_connected: Option<bool>,
    /// The last note about the hardware (a device lost or back), for STATUSTEXT.
    pub hal_note: Note,
    /// Every device of the HAL is ready (always on the simulator).
    pub devices_ready: bool,
    /// The flight log is written (`None`: no flight log; `Some(false)`: it cannot be — a full
    /// or read-only disk; SYS_STATUS's logging bits).
    pub logging: Option<bool>,
}

/// A short text with a counter, kept in the (copied) snapshot without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Note {
    /// Incremented for each new note.
    pub seq: u32,
    len: u8,
    buf: [u8; 120],
}

impl Default for Note {
    fn default() -> Self {
        Self {
            seq: 0,
            len: 0,
            buf: [0; 120],
        }
    }
}

impl Note {
    /// The next note after `self`, saying `text` (cut at 120 bytes, on a character boundary).
    pub fn next(&self, text: &str) -> Self {
        let mut end = text.len().min(120);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let mut buf = [0u8; 120];
        buf[..end].copy_from_slice(&text.as_bytes()[..end]);
        Self {
            seq: self.seq.wrapping_add(1),
            len: end as u8,
            buf,
        }
    }

    /// The text.
    pub fn text(&self) -> &str {
        std::str::from_utf8(&self.buf[..usize::from(self.len)]).unwrap_or("")
    }
}

/// What changed between two looks at the HAL's devices, as notes for the operator.
pub fn device_notes(before: &[t3_hal::DeviceStatus], now: &[t3_hal::DeviceStatus]) -> Vec<String> {
    let mut notes = Vec::new();
    for d in now {
        let old = before.iter().find(|b| b.name == d.name);
        let was_ready = old.is_none_or(|b| b.ready);
        if was_ready && !d.ready {
            notes.push(format!(
                "{} lost: {}",
                d.name,
                d.last_error.as_deref().unwrap_or("no answer")
            ));
        } else if !was_ready && d.ready {
            notes.push(format!("{} back (reconnection {})", d.name, d.reconnects));
        }
    }
    notes
}

/// Which sensors deliver (a sample within their timeout: 50 ms IMUs, 0.5 s mag and baro, 1 s GNSS).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorHealth {
    /// Both IMUs.
    pub imu: bool,
    /// Magnetometer.
    pub mag: bool,
    /// Barometer.
    pub baro: bool,
    /// GNSS.
    pub gnss: bool,
}

impl Snapshot {
    /// The estimated position, geodetic.
    pub fn position(&self) -> Option<GeoPoint> {
        let p = self.estimate.position;
        self.origin
            .map(|o| LocalFrame::new(o).to_geo(&[p[0], p[1], p[2]]))
    }
}

/// An initial snapshot (before the first tick).
pub fn initial_snapshot() -> Snapshot {
    Snapshot {
        t: 0.0,
        armed: false,
        mode: FlightMode::Hold,
        landed: true,
        estimate: FlightCore::new(
            &t3_config::Vehicle::default(),
            FuselageMode::Level,
            ServoMode::Torque,
        )
        .estimate(),
        origin: None,
        home: None,
        battery_v: f64::NAN,
        battery_a: f64::NAN,
        battery_remaining: f64::NAN,
        battery_drawn_mah: f64::NAN,
        battery_warning: 0,
        phase: crate::commander::FlightPhase::OnGround,
        orbit: None,
        failsafe: crate::failsafe::Decision::default(),
        gnss: None,
        throttle: 0.0,
        sensors: SensorHealth::default(),
        prearm_ok: false,
        hal_note: Note::default(),
        devices_ready: true,
        logging: None,
        late_ticks: 0,
        tick_work: t3_hal::TickWork::default(),
        mission: MissionStatus {
            state: crate::commander::MissionState::NoMission,
            ..MissionStatus::default()
        },
        events: crate::commander::Events::default(),
        fuselage: FuselageMode::Level,
        actuators: t3_hal::types::ActuatorCommand::Disarmed,
        imu_fp: None,
        imu_tgp: None,
        baro: None,
        mag: None,
        gcs_connected: None,
    }
}
