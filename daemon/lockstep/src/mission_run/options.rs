//! How a mission is run and judged ([`RunOptions`]) and the faults that can be injected into it
//! ([`FaultSpec`], `--fault KIND@T`).

use super::*;

/// How to run and judge a mission.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Noise seed.
    pub seed: u64,
    /// Simulated seconds per wall-clock second (`None`: as fast as possible).
    pub speed: Option<f64>,
    /// Steady wind: speed, m/s, and the direction it blows from, degrees.
    pub wind: Option<(f64, f64)>,
    /// What the fuselage does.
    pub fuselage: FuselageMode,
    /// Largest distance of the flown track from the planned one, m.
    pub corridor_m: f64,
    /// Largest fuselage tilt in `level` mode, degrees.
    pub level_tilt_deg: f64,
    /// Give up after this much simulated time, s (`None`: from the plan's length).
    pub timeout_s: Option<f64>,
    /// The simulator's physics rate, Hz: a multiple of the flight core's 500 Hz (1000 by
    /// default, the rate the simulator is validated at; 500 runs about 1.5× faster).
    pub physics_hz: f64,
    /// UTC at the start of the run, Unix seconds: the vehicle's clock, which NAV_DELAY's
    /// time-of-day form waits for. 0 (midnight) by default, so a run is the same every day.
    pub utc_start: f64,
    /// Write the flight's ULog (from the first tick, so that it can be replayed) into this
    /// directory.
    pub log_dir: Option<std::path::PathBuf>,
    /// Faults to inject, each at its time: the run then passes when the failsafe the fault
    /// calls for fired and the vehicle ended on the ground, disarmed (and at home when it
    /// returned), instead of flying the mission.
    pub faults: Vec<FaultSpec>,
    /// Parameters set before the flight (name, value), as over MAVLink.
    pub params: Vec<(String, f64)>,
    /// The GNSS the vehicle flies with.
    pub gnss: crate::scenario::GnssGrade,
    /// Gusts on the steady wind: their standard deviation, m/s (0: none).
    pub gust_m_s: f64,
    /// The battery's charge at take-off, a fraction (`None`: full).
    pub battery_remaining: Option<f64>,
    /// How the simulated vehicle differs from its description; the flight software flies the
    /// description, as on a real airframe.
    pub dispersion: VehicleDispersion,
}

/// How the simulated vehicle differs from its description (a campaign's draws, `t3d mission
/// run --tgp-mass … --fp-cg …`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleDispersion {
    /// The thrust part's mass, kg (its inertia scaled with it).
    pub tgp_mass_kg: Option<f64>,
    /// The fuselage's mass, kg (its inertia scaled with it).
    pub fp_mass_kg: Option<f64>,
    /// The whole vehicle's mass, kg: both parts (after the two above) scaled to it.
    pub vehicle_mass_kg: Option<f64>,
    /// The fuselage's centre of mass off its described place, FP frame (x forward, y right,
    /// z down), m.
    pub fp_cg_offset_m: [f64; 3],
    /// Turn-on accelerometer bias of each IMU, m/s²: the standard deviation each axis's bias is
    /// drawn with (from the run's seed).
    pub accel_bias_m_s2: Option<f64>,
    /// Turn-on gyro bias, rad/s, likewise.
    pub gyro_bias_rad_s: Option<f64>,
}

/// `v` (when given) finite and in `lo..=hi`, else an error naming it.
fn check(name: &str, v: Option<f64>, lo: f64, hi: f64) -> Result<(), String> {
    match v {
        Some(x) if !(x.is_finite() && (lo..=hi).contains(&x)) => {
            Err(format!("{name}: {x} is outside {lo}..={hi}"))
        }
        _ => Ok(()),
    }
}

impl RunOptions {
    /// Refuses dispersions out of range: the vehicle's ([`VehicleDispersion::validate`]),
    /// gusts beyond 10 m/s, a battery charge that is not a fraction. What `run` checks first,
    /// and what the command line and a campaign spec are checked with.
    pub fn check_dispersion(&self) -> Result<(), String> {
        self.dispersion.validate()?;
        check("gusts, m/s", Some(self.gust_m_s), 0.0, 10.0)?;
        check("battery, fraction", self.battery_remaining, 0.0, 1.0)
    }
}

impl VehicleDispersion {
    /// Refuses what no airframe of this kind is: part masses outside 0.2–5 kg (the whole
    /// 0.5–8 kg), a CG more than 0.1 m off on an axis, biases beyond 1 m/s² or 0.2 rad/s,
    /// anything not finite.
    pub fn validate(&self) -> Result<(), String> {
        check("TGP mass, kg", self.tgp_mass_kg, 0.2, 5.0)?;
        check("FP mass, kg", self.fp_mass_kg, 0.2, 5.0)?;
        check("vehicle mass, kg", self.vehicle_mass_kg, 0.5, 8.0)?;
        for (axis, x) in ["x", "y", "z"].iter().zip(self.fp_cg_offset_m) {
            check(&format!("FP CG offset {axis}, m"), Some(x), -0.1, 0.1)?;
        }
        check("accelerometer bias, m/s²", self.accel_bias_m_s2, 0.0, 1.0)?;
        check("gyro bias, rad/s", self.gyro_bias_rad_s, 0.0, 0.2)?;
        Ok(())
    }

    /// The simulated vehicle: `nominal` with these differences.
    pub fn apply(&self, nominal: &t3_config::Vehicle) -> t3_config::Vehicle {
        let mut v = nominal.clone();
        let scale = |body: &mut t3_config::Body, mass: Option<f64>| {
            if let Some(m) = mass {
                let k = m / body.mass;
                body.mass = m;
                body.inertia = body.inertia.map(|j| j * k);
            }
        };
        scale(&mut v.tgp, self.tgp_mass_kg);
        scale(&mut v.fp, self.fp_mass_kg);
        if let Some(total) = self.vehicle_mass_kg {
            let k = total / (v.tgp.mass + v.fp.mass);
            let (m_t, m_f) = (v.tgp.mass * k, v.fp.mass * k);
            scale(&mut v.tgp, Some(m_t));
            scale(&mut v.fp, Some(m_f));
        }
        for imu in [&mut v.sensors.imu_tgp, &mut v.sensors.imu_fp] {
            if let Some(b) = self.accel_bias_m_s2 {
                imu.accel_bias_initial = b;
            }
            if let Some(b) = self.gyro_bias_rad_s {
                imu.gyro_bias_initial = b;
            }
        }
        v
    }
}

/// A fault `t3d mission run --fault KIND@T` injects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InjectedFault {
    /// A simulator fault.
    Sim(t3_hal::sim::SimFault),
    /// The battery's charge drops to this fraction.
    Battery(f64),
    /// The ground station falls silent.
    GcsLoss,
}

/// A fault and when it strikes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// Simulated time, s.
    pub at: f64,
    /// What.
    pub fault: InjectedFault,
}

/// The kinds `--fault` takes, for the help and the errors.
pub const FAULT_KINDS: &str = "gcs-loss, battery:FRACTION, gnss-loss, gnss-degraded, \
imu-tgp-stale, imu-fp-stale, imu-tgp-stuck, imu-fp-stuck, imu-tgp-implausible, \
imu-fp-implausible, accel-bias:M_S2, servo-stuck, servo-feedback, motor:INDEX, motor-weak:FRACTION, rc-loss";

impl std::str::FromStr for FaultSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        use t3_hal::sim::SimFault as F;
        use t3_hal::types::Part;
        let (kind, at) = s
            .rsplit_once('@')
            .ok_or_else(|| format!("{s:?}: expected KIND@SECONDS (kinds: {FAULT_KINDS})"))?;
        let at: f64 = at
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| format!("{s:?}: {at:?} is not a time in seconds"))?;
        let (name, arg) = match kind.split_once(':') {
            Some((n, a)) => (n, Some(a)),
            None => (kind, None),
        };
        let num = |lo: f64, hi: f64| -> Result<f64, String> {
            arg.and_then(|a| a.parse::<f64>().ok())
                .filter(|x| (lo..=hi).contains(x))
                .ok_or_else(|| format!("{s:?}: {name} takes a number in {lo}..={hi}"))
        };
        let fault = match name {
            "gcs-loss" => InjectedFault::GcsLoss,
            "battery" => InjectedFault::Battery(num(0.0, 1.0)?),
            "gnss-loss" => InjectedFault::Sim(F::GnssLoss),
            "gnss-degraded" => InjectedFault::Sim(F::GnssDegraded),
            "imu-tgp-stale" => InjectedFault::Sim(F::ImuStale(Part::Tgp)),
            "imu-fp-stale" => InjectedFault::Sim(F::ImuStale(Part::Fp)),
            "imu-tgp-stuck" => InjectedFault::Sim(F::ImuStuck(Part::Tgp)),
            "imu-fp-stuck" => InjectedFault::Sim(F::ImuStuck(Part::Fp)),
            "imu-tgp-implausible" => InjectedFault::Sim(F::ImuImplausible(Part::Tgp)),
            "imu-fp-implausible" => InjectedFault::Sim(F::ImuImplausible(Part::Fp)),
            "accel-bias" => {
                InjectedFault::Sim(F::AccelBias(Part::Fp, [num(-50.0, 50.0)?, 0.0, 0.0]))
            }
            "servo-stuck" => InjectedFault::Sim(F::ServoStuck),
            "servo-feedback" => InjectedFault::Sim(F::ServoFeedbackLoss),
            "motor" => InjectedFault::Sim(F::MotorFailure(num(0.0, 3.0)? as usize)),
            "motor-weak" => InjectedFault::Sim(F::MotorWeak(num(0.0, 1.0)?)),
            "rc-loss" => InjectedFault::Sim(F::RcLoss),
            _ => {
                return Err(format!(
                    "{s:?}: unknown fault {name:?} (kinds: {FAULT_KINDS})"
                ));
            }
        };
        Ok(FaultSpec { at, fault })
    }
}

impl FaultSpec {
    /// The failsafe this fault must raise.
    pub fn expected(&self) -> t3_vehicle::failsafe::Fault {
        use t3_hal::sim::SimFault as F;
        use t3_hal::types::Part;
        use t3_vehicle::failsafe::Fault;
        match self.fault {
            InjectedFault::GcsLoss => Fault::GcsLink,
            InjectedFault::Battery(_) => Fault::BatteryLow,
            InjectedFault::Sim(f) => match f {
                F::GnssLoss => Fault::GnssLost,
                F::GnssDegraded => Fault::GnssDegraded,
                F::ImuStale(Part::Tgp) | F::ImuStuck(Part::Tgp) | F::ImuImplausible(Part::Tgp) => {
                    Fault::ImuTgp
                }
                F::ImuStale(Part::Fp) | F::ImuStuck(Part::Fp) | F::ImuImplausible(Part::Fp) => {
                    Fault::ImuFp
                }
                F::AccelBias(..) => Fault::Estimator,
                F::ServoStuck | F::ServoFeedbackLoss => Fault::Servo,
                F::MotorFailure(_) => Fault::MotorFailure,
                F::MotorWeak(_) => Fault::MotorSaturation,
                F::RcLoss => Fault::Rc,
                // Not offered by `--fault` (a lockstep run has no watchdog): the HAL is the
                // tick source, as the primary IMU is.
                F::HalHang | F::HalFailure | F::HalStall(_) => Fault::ImuTgp,
            },
        }
    }

    /// Whether the vehicle may absorb this fault and fly on: a small accelerometer-bias step is
    /// learnt by the estimator without a divergence; motors that still lift the vehicle with a
    /// margin keep out of saturation. Such a flight is then judged as a mission without a fault
    /// (completed, on track, no failsafe) instead of on the failsafe.
    pub fn absorbable(&self) -> bool {
        use t3_hal::sim::SimFault as F;
        matches!(
            self.fault,
            InjectedFault::Sim(F::AccelBias(..) | F::MotorWeak(_))
        )
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            speed: None,
            wind: None,
            fuselage: FuselageMode::Level,
            corridor_m: 5.0,
            level_tilt_deg: 5.0,
            timeout_s: None,
            physics_hz: 1000.0,
            utc_start: 0.0,
            log_dir: None,
            faults: Vec::new(),
            params: Vec::new(),
            gnss: crate::scenario::GnssGrade::Rtk,
            gust_m_s: 0.0,
            battery_remaining: None,
            dispersion: VehicleDispersion::default(),
        }
    }
}
