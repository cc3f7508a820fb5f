//! The flight thread: the HAL, the flight core and the commander, once per tick, on a thread of
//! its own. Requests arrive through a bounded queue drained at the start of each tick (a full
//! queue refuses, it never blocks the async side or the tick); the latest state leaves through a
//! `watch` channel (the flight thread only ever replaces the value — it never waits on a reader).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use t3_hal::Hal;
use t3_hal::geo::{GeoPoint, LocalFrame};

use crate::commander::{Commander, FlightMode, MissionStatus, Outcome, Request};
use crate::core::{Estimate, FlightCore, FuselageMode, ServoMode};

/// A request with the channel its answer goes back on.
#[derive(Debug)]
pub struct Envelope {
    /// The request.
    pub request: Request,
    /// Where the outcome goes (a send never blocks).
    pub reply: tokio::sync::oneshot::Sender<Outcome>,
}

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
    /// The commander's last event (a counter and the text), for STATUSTEXT.
    pub event: (u32, &'static str),
    /// What the fuselage does.
    pub fuselage: FuselageMode,
    /// The actuator command of the tick.
    pub actuators: t3_hal::types::ActuatorCommand,
    /// The last fuselage IMU sample.
    pub imu_fp: Option<t3_hal::types::ImuSample>,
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

/// A handle to send requests into the flight thread.
#[derive(Debug, Clone)]
pub struct Requests(SyncSender<Envelope>);

impl Requests {
    /// Queues a request; `None` when the queue is full (answer TEMPORARILY_REJECTED).
    pub fn send(&self, request: Request) -> Option<tokio::sync::oneshot::Receiver<Outcome>> {
        let (reply, rx) = tokio::sync::oneshot::channel();
        match self.0.try_send(Envelope { request, reply }) {
            Ok(()) => Some(rx),
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => None,
        }
    }
}

/// The flight thread's ends of the channels.
pub struct FlightChannels {
    pub(crate) requests: Receiver<Envelope>,
    snapshot: SyncSender<Snapshot>,
    pulse: Arc<Pulse>,
}

/// The flight thread's pulse, for the daemon's watchdog: a count of the ticks it published, and
/// why it ended once it has (set by [`Pulse::end`], or by the [`PulseGuard`] the thread holds
/// when it unwinds).
#[derive(Debug, Default)]
pub struct Pulse {
    ticks: std::sync::atomic::AtomicU64,
    ended: std::sync::Mutex<Option<String>>,
    stopped: AtomicBool,
}

impl Pulse {
    /// Ticks published so far.
    pub fn ticks(&self) -> u64 {
        self.ticks.load(Ordering::Relaxed)
    }

    /// Why the flight thread ended, once it has.
    pub fn ended(&self) -> Option<String> {
        self.ended.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// The flight thread stopped because it was asked to (not a failure).
    pub fn stopped(&self) -> bool {
        self.stopped.load(Ordering::Relaxed)
    }

    /// Records a stop that was asked for.
    pub fn stop_cleanly(&self) {
        self.stopped.store(true, Ordering::Relaxed);
    }

    /// Records why the flight thread ends (the first reason given stands).
    pub fn end(&self, why: &str) {
        let mut e = self.ended.lock().unwrap_or_else(|e| e.into_inner());
        if e.is_none() {
            *e = Some(why.to_owned());
        }
    }
}

/// Held by the flight thread: when it is dropped without a reason given (a panic unwinding),
/// the pulse records that the thread died.
pub struct PulseGuard(pub Arc<Pulse>);

impl Drop for PulseGuard {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.end("the flight thread panicked");
        } else if !self.0.stopped() {
            self.0.end("the flight thread ended");
        }
    }
}

impl FlightChannels {
    /// Publishes the snapshot of a tick without ever waiting: a relay thread puts it into the
    /// watch. Writing the watch takes its lock, which a telemetry task may hold for as long as
    /// that task is descheduled — and the flight thread, at real-time priority on the vehicle,
    /// must not wait on a normal-priority thread (the soak test saw 80 ms stalls). A full queue
    /// drops the snapshot: the next tick's follows 2 ms later.
    pub fn publish(&self, snapshot: Snapshot) {
        self.pulse.ticks.fetch_add(1, Ordering::Relaxed);
        let _ = self.snapshot.try_send(snapshot);
    }

    /// The pulse the watchdog reads.
    pub fn pulse(&self) -> Arc<Pulse> {
        self.pulse.clone()
    }
}

/// Creates the channels: the request handle, the snapshot receiver, and the flight side (and
/// the relay thread between the flight side and the snapshot's watch, which ends with it).
pub fn channels(
    initial: Snapshot,
) -> (
    Requests,
    tokio::sync::watch::Receiver<Snapshot>,
    FlightChannels,
) {
    // Bounded: 64 requests are far more than any ground station sends within one tick.
    let (tx, rx) = std::sync::mpsc::sync_channel(64);
    let (stx, srx) = tokio::sync::watch::channel(initial);
    let (ptx, prx) = std::sync::mpsc::sync_channel::<Snapshot>(4);
    std::thread::Builder::new()
        .name("snapshot".into())
        .spawn(move || {
            while let Ok(mut s) = prx.recv() {
                while let Ok(newer) = prx.try_recv() {
                    s = newer;
                }
                stx.send_replace(s);
            }
        })
        .map_err(|e| tracing::error!("snapshot relay thread: {e}"))
        .ok();
    (
        Requests(tx),
        srx,
        FlightChannels {
            requests: rx,
            snapshot: ptx,
            pulse: Arc::default(),
        },
    )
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
            state: 1,
            ..MissionStatus::default()
        },
        event: (0, ""),
        fuselage: FuselageMode::Level,
        actuators: t3_hal::types::ActuatorCommand::Disarmed,
        imu_fp: None,
        baro: None,
        mag: None,
        gcs_connected: None,
    }
}

/// Applies a validated parameter to the core or the commander.
pub(crate) fn apply_param(
    core: &mut FlightCore,
    commander: &mut Commander,
    index: usize,
    value: f64,
) {
    let Some(def) = crate::params::PARAMS.get(index) else {
        return;
    };
    let p = core.position_params_mut();
    match def.name {
        "MPC_XY_P" => p.k_pos[0] = value,
        "MPC_Z_P" => p.k_pos[1] = value,
        "MPC_XY_VEL_P_ACC" => p.k_vel[0] = value,
        "MPC_Z_VEL_P_ACC" => p.k_vel[1] = value,
        "MPC_TILTMAX_AIR" => p.tilt_max = value.to_radians(),
        "MIS_TAKEOFF_ALT" => commander.params_mut().takeoff_altitude = value,
        "RTL_RETURN_ALT" => commander.params_mut().return_altitude = value,
        "MPC_XY_CRUISE" => commander.params_mut().cruise_speed = value,
        "COM_OF_LOSS_T" => commander.params_mut().offboard_loss = value,
        "GF_ACTION" => commander.params_mut().fence_action = value as i32,
        "GF_MAX_VER_DIST" => commander.params_mut().fence_max_height = value,
        "T3_FUSE_MODE" => core.set_fuselage_mode(if value >= 0.5 {
            FuselageMode::Follow
        } else {
            FuselageMode::Level
        }),
        "T3_SERVO_MODE" => core.set_servo_mode(if value >= 0.5 {
            ServoMode::Position
        } else {
            ServoMode::Torque
        }),
        _ => {}
    }
}

/// One vehicle's flight software, tick by tick: the flight core, the commander and the
/// bookkeeping of the telemetry snapshot. The flight thread drives it from the queue; the mission
/// runner drives it in lockstep — the same code.
pub struct FlightLoop {
    core: FlightCore,
    commander: Commander,
    imu_fp: Option<t3_hal::types::ImuSample>,
    baro: Option<t3_hal::types::BaroSample>,
    mag: Option<t3_hal::types::MagSample>,
    battery: (f64, f64),
    gnss: Option<t3_hal::types::GnssSample>,
    max_collective: f64,
    /// Time of each sensor's last sample: IMU (both), mag, baro, GNSS.
    last: [f64; 4],
    /// Home is set once the estimate is good (as PX4 does), and again at each arming.
    home_pre_arm: Option<nalgebra::Vector3<f64>>,
    /// The setpoint the core flew this tick (the flight log records it for replay).
    core_setpoint: Option<crate::core::position_control::PositionSetpoint>,
    now: f64,
    /// Joint travel (roll, pitch), rad: bounds a fuselage posture.
    joint_travel: [f64; 2],
    /// The failsafe monitor, and its last decision.
    monitor: crate::failsafe::Monitor,
    decision: crate::failsafe::Decision,
    /// Time of the last servo feedback, s.
    last_servo: f64,
    /// The pre-arm checks passed at their last run (every 25 ticks while disarmed).
    prearm_ok: bool,
    ticks: u64,
    /// An RC receiver's channel map, when flown from.
    rc_sticks: Option<crate::commander::RcSticks>,
}

impl FlightLoop {
    /// The software for `vehicle`, disarmed.
    pub fn new(vehicle: &t3_config::Vehicle) -> Self {
        Self {
            core: FlightCore::new(vehicle, FuselageMode::Level, ServoMode::Torque),
            commander: Commander::new(
                vehicle.total_mass() * vehicle.gravity,
                4.0 * vehicle.rotors.max_thrust,
            ),
            imu_fp: None,
            baro: None,
            mag: None,
            battery: (f64::NAN, f64::NAN),
            gnss: None,
            max_collective: 4.0 * vehicle.rotors.max_thrust,
            last: [f64::NEG_INFINITY; 4],
            home_pre_arm: None,
            core_setpoint: None,
            now: 0.0,
            joint_travel: [
                vehicle.joint.roll_travel_deg.to_radians(),
                vehicle.joint.pitch_travel_deg.to_radians(),
            ],
            monitor: crate::failsafe::Monitor::new(
                crate::failsafe::FailsafeParams::default(),
                crate::failsafe::BatteryModel::of(vehicle),
            ),
            decision: crate::failsafe::Decision::default(),
            last_servo: f64::NEG_INFINITY,
            prearm_ok: false,
            ticks: 0,
            rc_sticks: None,
        }
    }

    /// What the pre-arm checks look at now.
    fn preflight_context<'a>(&'a self, est: &'a Estimate) -> crate::preflight::Context<'a> {
        crate::preflight::Context {
            mode: self.commander.mode(),
            estimate: est,
            sensors: self.sensor_health(),
            gnss: self.gnss.as_ref(),
            battery_remaining: self.monitor.battery_remaining(),
            servo_age: self.now - self.last_servo,
            faults: self.decision.active,
            failsafe: self.monitor.params(),
            commander: &self.commander,
        }
    }

    /// The pre-arm checks now: the first refusal, if any.
    pub fn preflight(&self) -> Result<(), crate::preflight::Refusal> {
        let est = self.core.estimate();
        crate::preflight::run(&self.preflight_context(&est))
    }

    fn sensor_health(&self) -> SensorHealth {
        let now = self.now;
        SensorHealth {
            imu: now - self.last[0] < 0.05,
            mag: now - self.last[1] < 0.5,
            baro: now - self.last[2] < 0.5,
            gnss: now - self.last[3] < 1.0,
        }
    }

    /// The failsafe monitor.
    pub fn monitor(&self) -> &crate::failsafe::Monitor {
        &self.monitor
    }

    /// The failsafe monitor's decision of the last tick.
    pub fn failsafe(&self) -> crate::failsafe::Decision {
        self.decision
    }

    /// The flight core.
    pub fn core(&self) -> &FlightCore {
        &self.core
    }

    /// The commander.
    pub fn commander(&self) -> &Commander {
        &self.commander
    }

    /// One tick's state for the flight log (`truth`: the simulator's, where there is one).
    pub fn log_sample(
        &self,
        tick: &t3_hal::types::Tick,
        snapshot: Snapshot,
        truth: Option<t3_hal::TruthSample>,
    ) -> crate::flight_log::LogSample {
        crate::flight_log::LogSample {
            tick: *tick,
            snapshot,
            core: *self.core.status(),
            utc: self.commander.utc(),
            setpoint: self.commander.setpoint(),
            truth,
            core_input: crate::flight_log::CoreInput {
                setpoint: self.core_setpoint,
                thrust_limit: self.core.thrust_limit(),
                fuselage: self.core.fuselage_mode(),
                servo_mode: self.core.servo_mode(),
                failed_imu: self.core.failed_imu(),
                servo_failed: self.core.servo_failed(),
            },
            failsafe: (self.decision, self.monitor.battery_remaining()),
        }
    }

    /// Sets the vehicle's clock: UTC (Unix seconds) at flight time zero (see
    /// [`Commander::set_utc_at_zero`]).
    pub fn set_utc_at_zero(&mut self, utc: f64) {
        self.commander.set_utc_at_zero(utc);
    }

    /// Handles a request between ticks (parameters and the fuselage go to the core).
    pub fn request(&mut self, request: Request) -> Outcome {
        match request {
            Request::Param { index, value } => {
                if let Some(def) = crate::params::PARAMS.get(index) {
                    crate::failsafe::apply_param(self.monitor.params_mut(), def.name, value);
                }
                apply_param(&mut self.core, &mut self.commander, index, value)
            }
            Request::Fuselage(mode) => self.core.set_fuselage_mode(mode),
            Request::Arm { force } if !self.commander.armed() => {
                if force {
                    tracing::warn!("arming forced: pre-arm checks skipped");
                    self.commander
                        .announce("Arming forced: pre-arm checks skipped");
                } else if let Err(refusal) = self.preflight() {
                    tracing::info!(check = refusal.check, "{refusal}");
                    return Outcome::Denied(refusal.to_string());
                }
            }
            _ => {}
        }
        let est = self.core.estimate();
        self.commander.handle(request, &est)
    }

    /// Records a tick's samples (before the requests of the tick are handled).
    pub fn observe(&mut self, tick: &t3_hal::types::Tick) {
        let now = tick.now.as_secs_f64();
        self.now = now;
        if let Some(b) = tick.battery {
            self.battery = (b.voltage, b.current);
        }
        if tick.gnss.is_some() {
            self.gnss = tick.gnss;
            self.last[3] = now;
        }
        if tick.imu_tgp.is_some() && tick.imu_fp.is_some() {
            self.last[0] = now;
        }
        if tick.mag.is_some() {
            self.last[1] = now;
            self.mag = tick.mag;
        }
        if tick.baro.is_some() {
            self.last[2] = now;
            self.baro = tick.baro;
        }
        if tick.imu_fp.is_some() {
            self.imu_fp = tick.imu_fp;
        }
        if tick.servo.is_some() {
            self.last_servo = now;
        }
        self.commander
            .set_frame(self.core.origin().map(LocalFrame::new));
        // An RC receiver flown from: its sticks are stick input, as MANUAL_CONTROL is.
        if let (Some(map), Some(rc)) = (self.rc_sticks, tick.rc)
            && !rc.failsafe
            && let Some(input) = map.input(&rc)
        {
            self.request(Request::Manual(input));
        }
    }

    /// Flies from an RC receiver's sticks (`None`: the receiver, if any, is only watched).
    pub fn set_rc_sticks(&mut self, sticks: Option<crate::commander::RcSticks>) {
        self.rc_sticks = sticks;
    }

    /// The control part of a tick: the commander's guidance, the core's update; the actuator
    /// command to write.
    pub fn control(&mut self, tick: &t3_hal::types::Tick) -> t3_hal::types::ActuatorCommand {
        let est = self.core.estimate();
        self.check_failsafes(tick, &est);
        let guidance = self
            .commander
            .update(self.now, &est, self.core.status().thrust);
        self.core.set_thrust_limit(guidance.thrust_limit);
        if let Some((roll, pitch)) = self.commander.take_posture() {
            self.core
                .set_fuselage_mode(FuselageMode::posture(roll, pitch, self.joint_travel));
        }
        let cmd = self.core.update(tick, guidance.setpoint.as_ref());
        self.core_setpoint = guidance.setpoint;
        let est_now = self.core.estimate();
        if self.home_pre_arm.is_none() && est_now.healthy {
            self.home_pre_arm = Some(est_now.position);
        }
        cmd
    }

    /// The failsafe monitor's look at this tick: the flight core degrades around a failed IMU or
    /// servo, and the commander acts on a new fault.
    fn check_failsafes(&mut self, tick: &t3_hal::types::Tick, est: &Estimate) {
        use crate::failsafe::Fault;
        use t3_hal::types::Part;
        let c = &self.commander;
        let (roll, pitch, _) = est.q_tgp.euler_angles();
        let mixer = &self.core.status().mixer;
        let obs = crate::failsafe::Observation {
            now: self.now,
            armed: c.armed(),
            flying: c.armed() && !c.landed(),
            tick,
            gcs_connected: c.gcs_connected(),
            offboard_lost: c.offboard_lost(),
            manual_lost: c.manual_lost(),
            fence_breached: c.fence_breached(),
            tgp_roll_pitch: [roll, pitch],
            fuselage: self.core.fuselage_mode(),
            joint_tracking: self.core.status().joint_tracking,
            saturated: mixer.thrust_saturated || mixer.saturated[0] || mixer.saturated[1],
            ekf: self.core.ekf().status(),
            battery: self.battery,
        };
        let d = self.monitor.update(&obs);
        self.decision = d;
        self.ticks += 1;
        if self.commander.armed() {
            self.prearm_ok = true;
        } else if self.ticks % 25 == 1 {
            self.prearm_ok = crate::preflight::passes(&self.preflight_context(est));
        }
        let failed_imu = if d.active.contains(Fault::ImuTgp) {
            Some(Part::Tgp)
        } else if d.active.contains(Fault::ImuFp) {
            Some(Part::Fp)
        } else {
            None
        };
        if failed_imu != self.core.failed_imu() {
            self.core.set_failed_imu(failed_imu);
        }
        // Saturated motors cannot give the thrust part the torques to move against the
        // fuselage as well as to fly: the joint is locked (`follow`) and the vehicle lands as
        // one rigid body (measured: motor-weak:0.65 lands at 0.01 m/s so, and tips over at
        // the touchdown without).
        if d.active.contains(Fault::MotorSaturation)
            && self.core.fuselage_mode() != FuselageMode::Follow
        {
            self.core.set_fuselage_mode(FuselageMode::Follow);
        }
        if d.active.contains(Fault::Servo) && !self.core.servo_failed() {
            self.core.set_servo_failed();
        } else if !d.active.contains(Fault::Servo)
            && self.core.servo_failed()
            && !self.commander.armed()
        {
            // Landed and disarmed, the fault let go (the monitor's latch ends with the flight):
            // the servos are trusted again, so the pre-arm checks judge the joint as it is now —
            // armable again once it is back at its centre.
            self.core.clear_servo_failed();
        }
        if let Some((fault, action)) = d.new {
            tracing::warn!(fault = fault.name(), action = action.name(), "failsafe");
            // The commander acted on these itself, and said so.
            let told = matches!(fault, Fault::Offboard | Fault::Geofence | Fault::Rc);
            if !(told && action == crate::failsafe::Action::Warn) {
                self.commander.failsafe(fault, action, est);
            }
        }
    }

    /// The telemetry snapshot after a tick.
    pub fn snapshot(&self, cmd: t3_hal::types::ActuatorCommand, late_ticks: u64) -> Snapshot {
        let now = self.now;
        let (core, commander) = (&self.core, &self.commander);
        let origin = core.origin();
        let home = commander
            .home()
            .or(self.home_pre_arm)
            .and_then(|h| origin.map(|o| LocalFrame::new(o).to_geo(&[h[0], h[1], h[2]])));
        Snapshot {
            t: now,
            armed: commander.armed(),
            mode: commander.mode(),
            landed: commander.landed(),
            estimate: core.estimate(),
            origin,
            home,
            battery_v: self.battery.0,
            battery_a: self.battery.1,
            gnss: self.gnss,
            throttle: if commander.armed() {
                core.status().thrust / self.max_collective
            } else {
                0.0
            },
            late_ticks,
            tick_work: t3_hal::TickWork::default(),
            mission: commander.mission_status(),
            event: commander.event(),
            fuselage: core.fuselage_mode(),
            actuators: cmd,
            imu_fp: self.imu_fp,
            baro: self.baro,
            mag: self.mag,
            gcs_connected: commander.gcs_connected(),
            hal_note: Note::default(),
            devices_ready: true,
            logging: None,
            sensors: self.sensor_health(),
            prearm_ok: self.prearm_ok,
        }
    }
}

/// Runs the flight loop on `hal` until `stop` is set or the HAL fails. `utc_at_zero` sets the
/// vehicle's clock (UTC, Unix seconds, at flight time zero); `rc_sticks` flies from an RC
/// receiver's sticks.
pub fn run_flight<H: Hal>(
    vehicle: &t3_config::Vehicle,
    mut hal: H,
    ch: FlightChannels,
    stop: Arc<AtomicBool>,
    utc_at_zero: Option<f64>,
    rc_sticks: Option<crate::commander::RcSticks>,
    log: Option<crate::flight_log::LogSender>,
) -> Result<(), t3_hal::HalError> {
    let mut fl = FlightLoop::new(vehicle);
    fl.set_rc_sticks(rc_sticks);
    if let Some(utc) = utc_at_zero {
        fl.set_utc_at_zero(utc);
    }
    let mut devices = hal.devices();
    let mut note = Note::default();
    let mut ticks = 0u64;
    let mut last_cmd = t3_hal::types::ActuatorCommand::Disarmed;
    let mut last_logging = log.as_ref().map(|_| true);
    while !stop.load(Ordering::Relaxed) {
        let tick = match hal.wait_tick() {
            Ok(t) => t,
            // The primary IMU fell silent (a device lost): the flight thread lives on, holding
            // the last command, and says so; the estimator sees no samples and is unhealthy.
            Err(t3_hal::HalError::ImuTimeout { timeout_ms }) => {
                if note.text() != "primary IMU silent" {
                    tracing::warn!("no primary IMU sample within {timeout_ms} ms");
                    note = note.next("primary IMU silent");
                }
                hal.write_actuators(&last_cmd)?;
                let mut snap = fl.snapshot(last_cmd, hal.late_ticks());
                snap.hal_note = note;
                snap.devices_ready = false;
                ch.publish(snap);
                continue;
            }
            Err(e) => return Err(e),
        };
        ticks += 1;
        if ticks.is_multiple_of(250) {
            let now = hal.devices();
            for text in device_notes(&devices, &now) {
                tracing::warn!("{text}");
                note = note.next(&text);
            }
            devices = now;
        }
        fl.observe(&tick);
        while let Ok(env) = ch.requests.try_recv() {
            if let (Some(l), Request::Param { index, value }) = (&log, &env.request) {
                l.send(crate::flight_log::LogRecord::Param(*index, *value));
            }
            let outcome = fl.request(env.request);
            // The requester may have given up waiting: nothing to do then.
            let _ = env.reply.send(outcome);
        }
        let cmd = fl.control(&tick);
        hal.write_actuators(&cmd)?;
        last_cmd = cmd;
        let logging = log.as_ref().map(crate::flight_log::LogSender::healthy);
        if logging != last_logging {
            match logging {
                Some(false) => {
                    note = note.next("Flight log cannot be written (disk full or read-only?)")
                }
                Some(true) if last_logging == Some(false) => {
                    note = note.next("Flight log written again")
                }
                _ => {}
            }
            last_logging = logging;
        }
        let mut snap = fl.snapshot(cmd, hal.late_ticks());
        snap.tick_work = hal.tick_work();
        snap.hal_note = note;
        snap.devices_ready = devices.iter().all(|d| d.ready);
        snap.logging = logging;
        ch.publish(snap);
        if let Some(l) = &log {
            let sample = fl.log_sample(&tick, snap, hal.truth());
            l.send(crate::flight_log::LogRecord::Sample(sample));
        }
    }
    Ok(())
}
