//! The lockstep simulator backend: [`SimHal`] wraps a `t3-sim` [`World`]. Waiting for a tick
//! steps the physics (1 kHz) until the next flight-core tick (default 500 Hz); the sensors run at
//! their own rates with their latencies. It runs as fast as possible, or paced to the wall clock
//! at a speed factor for ground stations.

use nalgebra::Vector3;
use t3_sim::servo::ServoCommand;
use t3_sim::world::{Input, World, WorldParams};

use crate::device::ImuAccumulator;
use crate::geo::{GeoPoint, LocalFrame};
use crate::types::{
    ActuatorCommand, BaroSample, BatterySample, FixType, GnssSample, ImuSample, MagSample,
    ServoFeedback, ServoOutput, Tick, Timestamp,
};
use crate::{Hal, HalError};

/// How simulated time relates to the wall clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pacing {
    /// Lockstep at full speed (CI, scenarios).
    AsFastAsPossible,
    /// Paced: simulated time runs `speed` times as fast as the wall clock.
    RealTime {
        /// Speed factor (1 = real time).
        speed: f64,
    },
}

/// Settings of the simulator backend.
#[derive(Debug, Clone, PartialEq)]
pub struct SimHalConfig {
    /// The world (physics step, seed, ground, wind, start).
    pub world: WorldParams,
    /// Flight-core tick rate, Hz (a whole divisor of the physics rate).
    pub core_rate_hz: f64,
    /// Pacing.
    pub pacing: Pacing,
    /// Geodetic position of the simulator's NED origin (home).
    pub home: GeoPoint,
    /// An RC receiver bound to a transmitter (sticks centred, throttle low), delivering a frame
    /// every [`RC_FRAME_PERIOD`] — what the RC-loss failsafe watches.
    pub rc_receiver: bool,
}

/// The simulated RC receiver's frame period, s (CRSF at 50 Hz).
pub const RC_FRAME_PERIOD: f64 = 0.02;

/// The simulated transmitter's sticks at rest: centred, throttle (channel 3, AETR) low, µs.
pub const RC_CENTRED: [u16; 16] = {
    let mut c = [1500u16; 16];
    c[2] = 1000;
    c
};

impl Default for SimHalConfig {
    fn default() -> Self {
        Self {
            world: WorldParams::default(),
            core_rate_hz: 500.0,
            pacing: Pacing::AsFastAsPossible,
            home: GeoPoint {
                lat_deg: 47.397742,
                lon_deg: 8.545594,
                alt_m: 488.0,
            },
            rc_receiver: false,
        }
    }
}

/// A fault the simulator injects from the tick it is set until it is cleared, deterministically
/// (the failsafe scenarios of `t3d mission run --fault`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimFault {
    /// The GNSS receiver gives no more fixes.
    GnssLoss,
    /// The GNSS fixes degrade: accuracies of several metres, a wandering position, few satellites.
    GnssDegraded,
    /// An IMU stops sending.
    ImuStale(crate::types::Part),
    /// An IMU's readings freeze (the samples keep coming, with the same values).
    ImuStuck(crate::types::Part),
    /// An IMU reads far outside what the vehicle can do (a broken sensor, a loose connector).
    ImuImplausible(crate::types::Part),
    /// A bias step on an IMU's accelerometer, m/s², body FRD (the estimator is led astray).
    AccelBias(crate::types::Part, [f64; 3]),
    /// Both servos jam where they are (the gears hold whatever is commanded).
    ServoStuck,
    /// The servos' position feedback stops (they still take commands).
    ServoFeedbackLoss,
    /// A motor (index 0–3) stops.
    MotorFailure(usize),
    /// Every motor gives only this fraction of its thrust (worn, or too heavy a payload).
    MotorWeak(f64),
    /// The RC link drops: the receiver sends no more frames (ExpressLRS's "no pulses").
    RcLoss,
    /// The HAL itself hangs: `wait_tick` never returns (a driver deadlocked on a port), so the
    /// flight thread stops ticking. For drills of the daemon's watchdog.
    HalHang,
    /// The HAL fails: `wait_tick` returns an error (a device the HAL cannot run without), so
    /// the flight thread ends. For drills of the daemon's watchdog.
    HalFailure,
    /// The HAL stalls once for this many milliseconds of wall-clock time (a starved or
    /// descheduled thread), then ticks on. For drills of the daemon's watchdog.
    HalStall(u64),
}

/// The simulator as a HAL.
pub struct SimHal {
    world: World,
    steps_per_tick: u64,
    pacing: Pacing,
    frame: LocalFrame,
    command: ActuatorCommand,
    now: Timestamp,
    wall_start: Option<std::time::Instant>,
    min_thrust: f64,
    max_thrust: f64,
    late_ticks: u64,
    faults: Vec<SimFault>,
    /// Faults to inject at a simulated time, s (see [`SimHal::schedule`]).
    scheduled: Vec<(f64, SimFault)>,
    /// When the last pacing sleep ended (the software's work since is the tick's), and the
    /// work's record.
    woke: Option<std::time::Duration>,
    work: crate::TickWork,
    /// What a stuck IMU keeps reading (TGP, FP).
    frozen: [Option<ImuSample>; 2],
    /// Where jammed servos hold, rad.
    jammed: Option<[f64; 2]>,
    last_servo: [f64; 2],
    /// When the simulated RC receiver sends its next frame (`None`: no receiver).
    rc_next: Option<f64>,
    /// What its channels read, µs.
    rc_channels: [u16; 16],
}

impl SimHal {
    /// A simulated vehicle.
    pub fn new(vehicle: &t3_config::Vehicle, mut config: SimHalConfig) -> Result<Self, HalError> {
        let physics_hz = 1.0 / config.world.dt;
        let ratio = physics_hz / config.core_rate_hz;
        if !(ratio.is_finite() && ratio >= 1.0 && (ratio - ratio.round()).abs() < 1e-9) {
            return Err(HalError::Config(format!(
                "core rate {} Hz must divide the physics rate {physics_hz} Hz",
                config.core_rate_hz
            )));
        }
        if let Pacing::RealTime { speed } = config.pacing
            && !(speed.is_finite() && speed > 0.0)
        {
            return Err(HalError::Config(format!(
                "speed factor must be positive, got {speed}"
            )));
        }
        config.world.origin_altitude = config.home.alt_m;
        let world = World::new(vehicle, config.world.clone())?;
        Ok(Self {
            world,
            steps_per_tick: ratio.round() as u64,
            pacing: config.pacing,
            frame: LocalFrame::new(config.home),
            command: ActuatorCommand::Disarmed,
            now: Timestamp::default(),
            wall_start: None,
            min_thrust: vehicle.rotors.min_thrust,
            max_thrust: vehicle.rotors.max_thrust,
            late_ticks: 0,
            faults: Vec::new(),
            scheduled: Vec::new(),
            woke: None,
            work: crate::TickWork::default(),
            frozen: [None; 2],
            jammed: None,
            last_servo: [0.0; 2],
            rc_next: config.rc_receiver.then_some(0.0),
            rc_channels: RC_CENTRED,
        })
    }

    /// Moves the simulated transmitter's sticks: what the RC receiver's channels read from the
    /// next frame on, µs ([`RC_CENTRED`] at the start).
    pub fn set_rc_channels(&mut self, channels: [u16; 16]) {
        self.rc_channels = channels;
    }

    /// Injects `fault` from the next tick on (a second of the same kind replaces the first).
    pub fn inject(&mut self, fault: SimFault) {
        self.faults
            .retain(|f| std::mem::discriminant(f) != std::mem::discriminant(&fault) || f == &fault);
        if !self.faults.contains(&fault) {
            self.faults.push(fault);
        }
        if fault == SimFault::ServoStuck {
            self.jammed = Some(self.last_servo);
        }
    }

    /// Injects `fault` once the simulated time reaches `at_s` (the daemon's drills: the flight
    /// thread owns the HAL, so a fault for later is given before it starts).
    pub fn schedule(&mut self, at_s: f64, fault: SimFault) {
        self.scheduled.push((at_s, fault));
    }

    /// Clears the injected faults `which` picks.
    pub fn clear_faults_where(&mut self, which: impl Fn(&SimFault) -> bool) {
        self.faults.retain(|f| !which(f));
        for (k, part) in [crate::types::Part::Tgp, crate::types::Part::Fp]
            .into_iter()
            .enumerate()
        {
            if !self.has(SimFault::ImuStuck(part)) {
                self.frozen[k] = None;
            }
        }
        if !self.has(SimFault::ServoStuck) {
            self.jammed = None;
        }
    }

    /// A failure as a ground station asks for it (MAV_CMD_INJECT_FAILURE), as faults of the
    /// simulator: GNSS off (no fixes), wrong or garbage (degraded fixes); an IMU (gyro or accel:
    /// the whole IMU here; instance 1 the thrust part's, 2 the fuselage's, 0 both) off (stale),
    /// stuck, garbage or wrong (implausible); a motor (1–4) off; the servos stuck (jammed where
    /// they are) or off (no feedback); the RC link off; the battery wrong (its charge drops to
    /// 10 %, the battery failsafes' drill). `Ok` mends the unit. Anything else is unsupported.
    fn failure_faults(
        &mut self,
        f: crate::failure::Failure,
    ) -> Result<&'static str, crate::failure::FailureRefused> {
        use crate::failure::{FailureKind as K, FailureRefused, FailureUnit as U};
        use crate::types::Part;
        let parts: &[Part] = match f.instance {
            0 => &[Part::Tgp, Part::Fp],
            1 => &[Part::Tgp],
            2 => &[Part::Fp],
            _ => &[],
        };
        let add = |hal: &mut Self, fault: SimFault| {
            if !hal.faults.contains(&fault) {
                hal.faults.push(fault);
            }
        };
        Ok(match (f.unit, f.kind) {
            (U::Gnss, K::Ok) if f.instance <= 1 => {
                self.clear_faults_where(|x| {
                    matches!(x, SimFault::GnssLoss | SimFault::GnssDegraded)
                });
                "Failure injection: GNSS mended"
            }
            (U::Gnss, K::Off) if f.instance <= 1 => {
                self.clear_faults_where(|x| matches!(x, SimFault::GnssDegraded));
                add(self, SimFault::GnssLoss);
                "Failure injected: GNSS off"
            }
            (U::Gnss, K::Wrong | K::Garbage) if f.instance <= 1 => {
                self.clear_faults_where(|x| matches!(x, SimFault::GnssLoss));
                add(self, SimFault::GnssDegraded);
                "Failure injected: GNSS degraded"
            }
            (U::Gyro | U::Accel, kind) if !parts.is_empty() => {
                let imu = |x: &SimFault, p: &[Part]| match x {
                    SimFault::ImuStale(q) | SimFault::ImuStuck(q) | SimFault::ImuImplausible(q) => {
                        p.contains(q)
                    }
                    _ => false,
                };
                let make: fn(Part) -> SimFault = match kind {
                    K::Ok => {
                        self.clear_faults_where(|x| imu(x, parts));
                        return Ok("Failure injection: IMU mended");
                    }
                    K::Off => SimFault::ImuStale,
                    K::Stuck => SimFault::ImuStuck,
                    K::Garbage | K::Wrong => SimFault::ImuImplausible,
                    _ => return Err(FailureRefused::Unsupported),
                };
                self.clear_faults_where(|x| imu(x, parts));
                for p in parts {
                    add(self, make(*p));
                }
                match (kind, f.instance) {
                    (K::Off, 0) => "Failure injected: both IMUs off",
                    (K::Off, 1) => "Failure injected: thrust-part IMU off",
                    (K::Off, _) => "Failure injected: fuselage IMU off",
                    (K::Stuck, 0) => "Failure injected: both IMUs stuck",
                    (K::Stuck, 1) => "Failure injected: thrust-part IMU stuck",
                    (K::Stuck, _) => "Failure injected: fuselage IMU stuck",
                    (_, 0) => "Failure injected: both IMUs implausible",
                    (_, 1) => "Failure injected: thrust-part IMU implausible",
                    _ => "Failure injected: fuselage IMU implausible",
                }
            }
            (U::Motor, K::Ok) if f.instance <= 4 => {
                let i = f.instance;
                self.clear_faults_where(|x| {
                    matches!(x, SimFault::MotorFailure(m) if i == 0 || *m + 1 == usize::from(i))
                });
                "Failure injection: motor mended"
            }
            (U::Motor, K::Off) if (1..=4).contains(&f.instance) => {
                self.inject(SimFault::MotorFailure(usize::from(f.instance) - 1));
                "Failure injected: motor off"
            }
            (U::Servo, K::Ok) => {
                self.clear_faults_where(|x| {
                    matches!(x, SimFault::ServoStuck | SimFault::ServoFeedbackLoss)
                });
                "Failure injection: servos mended"
            }
            (U::Servo, K::Stuck) => {
                self.inject(SimFault::ServoStuck);
                "Failure injected: servos stuck"
            }
            (U::Servo, K::Off) => {
                self.inject(SimFault::ServoFeedbackLoss);
                "Failure injected: servo feedback off"
            }
            (U::Rc, K::Ok) => {
                self.clear_faults_where(|x| matches!(x, SimFault::RcLoss));
                "Failure injection: RC mended"
            }
            (U::Rc, K::Off) => {
                self.inject(SimFault::RcLoss);
                "Failure injected: RC off"
            }
            (U::Battery, K::Wrong) => {
                let b = self.world.battery_mut();
                b.set_remaining(0.1);
                "Failure injected: battery at 10 %"
            }
            _ => return Err(FailureRefused::Unsupported),
        })
    }

    /// Clears every injected fault.
    pub fn clear_faults(&mut self) {
        self.faults.clear();
        self.frozen = [None; 2];
        self.jammed = None;
    }

    /// The faults injected now.
    pub fn faults(&self) -> &[SimFault] {
        &self.faults
    }

    fn has(&self, fault: SimFault) -> bool {
        self.faults.contains(&fault)
    }

    /// An IMU sample as the faults of `part` make it.
    fn faulty_imu(&mut self, part: crate::types::Part, s: Option<ImuSample>) -> Option<ImuSample> {
        use crate::types::Part;
        let k = usize::from(part == Part::Fp);
        let mut s = s?;
        if self.has(SimFault::ImuStale(part)) {
            return None;
        }
        if self.has(SimFault::ImuStuck(part)) {
            let f = *self.frozen[k].get_or_insert(s);
            s.gyro_frd = f.gyro_frd;
            s.accel_frd = f.accel_frd;
        }
        if self.has(SimFault::ImuImplausible(part)) {
            // A sign that flips every sample: rates and forces no airframe reaches.
            let sign = if s.t.as_micros() / 2000 % 2 == 0 {
                1.0
            } else {
                -1.0
            };
            s.gyro_frd = Vector3::new(40.0, -35.0, 30.0) * sign;
            s.accel_frd = Vector3::new(-400.0, 300.0, 500.0) * sign;
        }
        for f in &self.faults {
            if let SimFault::AccelBias(p, b) = f
                && *p == part
            {
                s.accel_frd += Vector3::new(b[0], b[1], b[2]);
            }
        }
        Some(s)
    }

    fn tick_period(&self) -> f64 {
        self.steps_per_tick as f64 * self.world.params().dt
    }

    /// The simulated world (truth, for scenarios and tests; the flight core never sees it).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The simulated world, mutable (fault injection).
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The local frame of the simulator's NED origin.
    pub fn frame(&self) -> &LocalFrame {
        &self.frame
    }

    fn input(&self) -> Input {
        match self.command {
            // Disarmed: motors stopped; the servos hold their neutral position (joint centred), as
            // powered servos do, so the TGP does not topple onto its stops.
            ActuatorCommand::Disarmed => Input {
                thrust: [0.0; 4],
                servo: ServoCommand::ShaftAngle(Default::default()),
            },
            ActuatorCommand::Armed { servos, .. } => {
                let m = self.command.motors();
                let mut thrust =
                    m.map(|u| self.min_thrust + u * (self.max_thrust - self.min_thrust));
                for f in &self.faults {
                    match *f {
                        SimFault::MotorFailure(i) => {
                            if let Some(t) = thrust.get_mut(i) {
                                *t = 0.0;
                            }
                        }
                        SimFault::MotorWeak(k) => {
                            thrust = thrust.map(|t| t * k.clamp(0.0, 1.0));
                        }
                        _ => {}
                    }
                }
                if let Some(a) = self.jammed {
                    return Input {
                        thrust,
                        servo: ServoCommand::ShaftAngle(a.into()),
                    };
                }
                Input {
                    thrust,
                    servo: match servos {
                        ServoOutput::Off => ServoCommand::Off,
                        ServoOutput::Angle(a) => ServoCommand::ShaftAngle(a.into()),
                        ServoOutput::Torque(t) => ServoCommand::ShaftTorque(t.into()),
                    },
                }
            }
        }
    }

    #[allow(clippy::disallowed_methods)] // the HAL owns the clock: pacing reads the wall clock here only
    fn pace(&mut self) {
        if let Pacing::RealTime { speed } = self.pacing {
            let start = *self.wall_start.get_or_insert_with(std::time::Instant::now);
            let period = std::time::Duration::from_secs_f64(self.tick_period() / speed);
            // The thread's own CPU time since the last sleep: the software's work, without the
            // time the host took the CPU away.
            let cpu = || {
                cpu_time::ThreadTime::try_now()
                    .ok()
                    .map(|t| t.as_duration())
            };
            if let Some(work) = self.woke.zip(cpu()).map(|(w, now)| now.saturating_sub(w)) {
                self.work.max_us = self.work.max_us.max(work.as_micros() as u64);
                if work > period {
                    self.work.overruns += 1;
                }
            }
            let due = std::time::Duration::from_secs_f64(self.world.time() / speed);
            let elapsed = start.elapsed();
            if due > elapsed {
                std::thread::sleep(due - elapsed);
            } else if elapsed - due > period {
                // More than a whole tick behind the wall clock: a missed deadline.
                self.late_ticks += 1;
            }
            self.woke = cpu();
        }
    }
}

impl SimHal {
    fn apply_faults(&mut self, tick: &mut Tick) {
        use crate::types::Part;
        tick.imu_tgp = self.faulty_imu(Part::Tgp, tick.imu_tgp);
        tick.imu_fp = self.faulty_imu(Part::Fp, tick.imu_fp);
        if self.has(SimFault::ServoFeedbackLoss) {
            tick.servo = None;
        }
        if self.has(SimFault::RcLoss) {
            tick.rc = None;
        }
        if self.has(SimFault::GnssLoss) {
            tick.gnss = None;
        }
        if self.has(SimFault::GnssDegraded)
            && let Some(g) = tick.gnss.as_mut()
        {
            // Multipath: the position wanders by metres over tens of seconds.
            let t = g.t.as_secs_f64();
            let n = 4.0 * (t / 7.0).sin();
            let e = 3.0 * (t / 11.0).cos();
            let p = self.frame.to_ned(&g.position);
            g.position = self.frame.to_geo(&[p[0] + n, p[1] + e, p[2]]);
            g.h_acc = g.h_acc.max(8.0);
            g.v_acc = g.v_acc.max(12.0);
            g.s_acc = g.s_acc.max(1.5);
            g.fix = FixType::Fix2d;
            g.satellites = 4;
        }
    }
}

fn stamp(t: f64) -> Timestamp {
    Timestamp::from_secs_f64(t)
}

fn v3(v: &t3_sim::math::Vec3) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

impl Hal for SimHal {
    fn inject_failure(
        &mut self,
        failure: crate::failure::Failure,
    ) -> Result<&'static str, crate::failure::FailureRefused> {
        self.failure_faults(failure)
    }

    fn wait_tick(&mut self) -> Result<Tick, HalError> {
        let now = self.world.time();
        while let Some(i) = self.scheduled.iter().position(|(at, _)| *at <= now) {
            let (_, f) = self.scheduled.swap_remove(i);
            self.inject(f);
        }
        if self.has(SimFault::HalFailure) {
            return Err(HalError::Device {
                device: "simulator",
                reason: "injected HAL failure".into(),
            });
        }
        if let Some(i) = self
            .faults
            .iter()
            .position(|f| matches!(f, SimFault::HalStall(_)))
            && let SimFault::HalStall(ms) = self.faults.swap_remove(i)
        {
            std::thread::sleep(std::time::Duration::from_millis(ms));
        }
        if self.has(SimFault::HalHang) {
            // Never returns, as a deadlocked driver.
            loop {
                std::thread::sleep(std::time::Duration::from_secs(3600));
            }
        }
        let input = self.input();
        let mut tick = Tick::default();
        let (mut tgp, mut fp) = (ImuAccumulator::default(), ImuAccumulator::default());
        for _ in 0..self.steps_per_tick {
            let out = self.world.step(&input)?;
            if let Some(s) = out.imu_tgp {
                tgp.add(&ImuSample {
                    t: stamp(s.t),
                    gyro_frd: v3(&s.gyro_frd),
                    accel_frd: v3(&s.accel_frd),
                    count: 1,
                });
            }
            if let Some(s) = out.imu_fp {
                fp.add(&ImuSample {
                    t: stamp(s.t),
                    gyro_frd: v3(&s.gyro_frd),
                    accel_frd: v3(&s.accel_frd),
                    count: 1,
                });
            }
            if let Some(g) = out.gps {
                let p = g.position_ned;
                tick.gnss = Some(GnssSample {
                    t: stamp(g.t),
                    position: self.frame.to_geo(&[p[0], p[1], p[2]]),
                    velocity_ned: v3(&g.velocity_ned),
                    h_acc: g.h_acc,
                    v_acc: g.v_acc,
                    s_acc: g.s_acc,
                    fix: FixType::Fix3d,
                    satellites: 16,
                });
            }
            if let Some(b) = out.baro {
                tick.baro = Some(BaroSample {
                    t: stamp(b.t),
                    pressure_pa: b.pressure_pa,
                    altitude_m: b.altitude_m,
                    temperature_c: b.temperature_c,
                });
            }
            if let Some(m) = out.mag {
                tick.mag = Some(MagSample {
                    t: stamp(m.t),
                    field_frd: v3(&m.field_frd),
                });
            }
            if let Some(s) = out.servo {
                tick.servo = Some(ServoFeedback {
                    t: stamp(s.t),
                    shaft_angle: [s.shaft_angle[0], s.shaft_angle[1]],
                });
            }
            if let Some(b) = out.battery {
                tick.battery = Some(BatterySample {
                    t: stamp(b.t),
                    voltage: b.voltage,
                    current: b.current,
                });
            }
        }
        self.now = stamp(self.world.time());
        tick.now = self.now;
        tick.imu_tgp = tgp.take();
        tick.imu_fp = fp.take();
        if let Some(s) = tick.servo {
            self.last_servo = s.shaft_angle;
        }
        if let Some(next) = self.rc_next.as_mut()
            && self.now.as_secs_f64() >= *next
        {
            *next += RC_FRAME_PERIOD;
            tick.rc = Some(crate::types::RcInput {
                t: self.now,
                channels: self.rc_channels,
                count: 16,
                link_quality: 100,
                failsafe: false,
            });
        }
        if !self.faults.is_empty() {
            self.apply_faults(&mut tick);
        }
        self.pace();
        Ok(tick)
    }

    fn write_actuators(&mut self, command: &ActuatorCommand) -> Result<(), HalError> {
        self.command = *command;
        Ok(())
    }

    fn now(&self) -> Timestamp {
        self.now
    }

    fn late_ticks(&self) -> u64 {
        self.late_ticks
    }

    fn tick_work(&self) -> crate::TickWork {
        self.work
    }

    fn truth(&self) -> Option<crate::TruthSample> {
        let tr = self.world.truth();
        let q = |r: &t3_sim::math::Mat3| {
            let m = nalgebra::Matrix3::from_fn(|i, j| r[(i, j)]);
            let u = nalgebra::UnitQuaternion::from_matrix(&m);
            [u.w, u.i, u.j, u.k]
        };
        let p = tr.fp.position_ned;
        Some(crate::TruthSample {
            fp_position: [p[0], p[1], p[2]],
            q_fp: q(&tr.fp.rotation),
            q_tgp: q(&tr.tgp.rotation),
            joint: [tr.joint.angles.roll, tr.joint.angles.pitch],
        })
    }
}
