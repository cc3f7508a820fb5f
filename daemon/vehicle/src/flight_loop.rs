//! [`FlightLoop`]: one vehicle's flight software, tick by tick — the flight core, the
//! commander, the failsafe monitor and the pre-arm checks — and [`apply_param`]. Sans-IO: the
//! flight thread (`t3_daemon::runtime`), the lockstep runners (`t3d mission run`, the
//! scenarios) and the tests drive the same code through [`FlightLoop::step`], the one place that
//! says in which order a tick does what; each gives its I/O edges as a [`TickEdges`].

use t3_hal::geo::LocalFrame;
use t3_hal::types::{ActuatorCommand, Tick};
use t3_hal::{Hal, HalError};

use crate::commander::{Commander, Outcome, Request};
use crate::status::{Note, SensorHealth, Snapshot};
use t3_core::{Estimate, FlightCore, FuselageMode, ServoMode};

/// Applies a validated parameter to the core or the commander, as the table says
/// ([`crate::params::Apply`]); [`FlightLoop::request`] also gives the failsafe monitor its own.
pub fn apply_param(core: &mut FlightCore, commander: &mut Commander, index: usize, value: f64) {
    use crate::params::Apply;
    match crate::params::PARAMS.get(index).map(|d| d.apply) {
        Some(Apply::Core(f)) => f(core, value),
        Some(Apply::Commander(f)) => f(commander.params_mut(), value),
        _ => {}
    }
}

/// The I/O edges of a tick, as a driver of a [`FlightLoop`] has them: where the tick's requests
/// come from, where the actuator command goes, where the result is published. The daemon's
/// flight thread (channels to the links, the HAL, the flight log), `t3d mission run` and the
/// scenarios (a simulator in lockstep, a plan or a script) each give one; [`WithHal`] is the
/// simplest (a HAL and a script, nothing published).
pub trait TickEdges {
    /// What writing the command may fail with.
    type Error;
    /// Hands the tick's requests to [`FlightLoop::request`] in the order they came — and does
    /// whatever else a driver does between observing and controlling (a script's wind, a
    /// fault injection). It sees the state the last tick left.
    fn requests(&mut self, fl: &mut FlightLoop);
    /// Writes the actuator command.
    fn write(&mut self, cmd: &ActuatorCommand) -> Result<(), Self::Error>;
    /// Publishes what the tick did (the snapshot, the flight log): `fl` as the tick left it.
    fn publish(&mut self, fl: &FlightLoop, tick: &Tick, cmd: ActuatorCommand);
}

/// The edges of a driver that holds a HAL: `script(fl, hal)` is the tick's requests (and
/// anything else it does to the HAL, e.g. a simulator's wind), the command goes to the HAL,
/// nothing is published. The tests' and small drivers' edges.
pub struct WithHal<'a, H, F> {
    /// The HAL the command is written to.
    pub hal: &'a mut H,
    /// The tick's script.
    pub script: F,
}

impl<H: Hal, F: FnMut(&mut FlightLoop, &mut H)> TickEdges for WithHal<'_, H, F> {
    type Error = HalError;
    fn requests(&mut self, fl: &mut FlightLoop) {
        (self.script)(fl, self.hal);
    }
    fn write(&mut self, cmd: &ActuatorCommand) -> Result<(), HalError> {
        self.hal.write_actuators(cmd)
    }
    fn publish(&mut self, _: &FlightLoop, _: &Tick, _: ActuatorCommand) {}
}

/// One vehicle's flight software, tick by tick: the flight core, the commander and the
/// bookkeeping of the telemetry snapshot. The flight thread drives it from the queue; the mission
/// runner drives it in lockstep — the same code.
pub struct FlightLoop {
    core: FlightCore,
    commander: Commander,
    imu_fp: Option<t3_hal::types::ImuSample>,
    imu_tgp: Option<t3_hal::types::ImuSample>,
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
    core_setpoint: Option<t3_core::position_control::PositionSetpoint>,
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
            imu_tgp: None,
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

    /// Tells the operator `text` (a STATUSTEXT through the commander's events), as the flight
    /// thread does when its HAL broke what a ground station asked it to.
    pub fn announce(&mut self, text: &'static str) {
        self.commander.announce(text);
    }

    /// The commander.
    pub fn commander(&self) -> &Commander {
        &self.commander
    }

    /// The setpoint the core flew in the last tick (the flight log records it for replay).
    pub fn core_setpoint(&self) -> Option<t3_core::position_control::PositionSetpoint> {
        self.core_setpoint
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
                if let Some(crate::params::Apply::Failsafe(f)) =
                    crate::params::PARAMS.get(index).map(|d| d.apply)
                {
                    f(self.monitor.params_mut(), value);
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

    /// One tick, in the one order every driver uses:
    ///
    /// 1. **observe** the tick's samples (sensor times and health, the local frame, an RC
    ///    receiver's sticks as stick input);
    /// 2. the driver's **requests** ([`TickEdges::requests`]), each through [`Self::request`]
    ///    (an arming runs the pre-arm checks there);
    /// 3. the **failsafe monitor** on this tick's samples, the flight core degraded around what
    ///    it declares failed, a new action handed to the commander; every 25 ticks while
    ///    disarmed, the **pre-arm checks** for the SYS_STATUS bit;
    /// 4. the **commander**'s guidance (setpoint, collective limit, a mission's posture);
    /// 5. the **flight core**: estimator, then control, then allocation, giving the command;
    /// 6. the command **written** ([`TickEdges::write`]); an error ends the tick there;
    /// 7. the result **published** ([`TickEdges::publish`]: snapshot, flight log).
    ///
    /// Which estimate the requests, the monitor and the commander see: the one the core made
    /// at the end of the last tick (`core.update` runs after them, in step 5), so they are one
    /// tick (2 ms) behind the samples of this tick; the core's own controllers use this tick's.
    pub fn step<E: TickEdges>(
        &mut self,
        tick: &Tick,
        edges: &mut E,
    ) -> Result<ActuatorCommand, E::Error> {
        self.observe(tick);
        edges.requests(self);
        let cmd = self.control(tick);
        edges.write(&cmd)?;
        edges.publish(self, tick, cmd);
        Ok(cmd)
    }

    /// [`Self::step`] with [`WithHal`]'s edges: `script(fl, hal)` between observing and
    /// controlling, the command to `hal`.
    pub fn step_with<H: Hal>(
        &mut self,
        tick: &Tick,
        hal: &mut H,
        script: impl FnMut(&mut FlightLoop, &mut H),
    ) -> Result<ActuatorCommand, HalError> {
        self.step(tick, &mut WithHal { hal, script })
    }

    /// Records a tick's samples (before the requests of the tick are handled).
    fn observe(&mut self, tick: &t3_hal::types::Tick) {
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
        if tick.imu_tgp.is_some() {
            self.imu_tgp = tick.imu_tgp;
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

    /// The control part of a tick: the failsafe monitor, the commander's guidance, the core's
    /// update; the actuator command to write.
    fn control(&mut self, tick: &t3_hal::types::Tick) -> t3_hal::types::ActuatorCommand {
        let est = self.core.estimate();
        self.check_failsafes(tick, &est);
        let active = self.decision.active;
        self.commander.set_horizontal_aided(
            !(active.contains(crate::failsafe::Fault::GnssLost)
                || active.contains(crate::failsafe::Fault::GnssDegraded)),
        );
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
            battery_remaining: self.monitor.battery_remaining(),
            battery_drawn_mah: self.monitor.battery_drawn_mah(),
            battery_warning: {
                use crate::failsafe::Fault;
                let a = self.monitor.active();
                [
                    Fault::BatteryLow,
                    Fault::BatteryCritical,
                    Fault::BatteryEmergency,
                ]
                .into_iter()
                .filter(|f| a.contains(*f))
                .count() as u8
            },
            phase: commander.phase(),
            orbit: commander.orbit_status(),
            failsafe: self.failsafe(),
            gnss: self.gnss,
            throttle: if commander.armed() {
                core.status().thrust / self.max_collective
            } else {
                0.0
            },
            late_ticks,
            tick_work: t3_hal::TickWork::default(),
            mission: commander.mission_status(),
            events: commander.events(),
            fuselage: core.fuselage_mode(),
            actuators: cmd,
            imu_fp: self.imu_fp,
            imu_tgp: self.imu_tgp,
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
