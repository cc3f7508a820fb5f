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
}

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
        }
    }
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
        })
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
                Input {
                    thrust: m.map(|u| self.min_thrust + u * (self.max_thrust - self.min_thrust)),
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
            let due = std::time::Duration::from_secs_f64(self.world.time() / speed);
            let elapsed = start.elapsed();
            if due > elapsed {
                std::thread::sleep(due - elapsed);
            } else if elapsed - due > std::time::Duration::from_secs_f64(self.tick_period() / speed)
            {
                // More than a whole tick behind the wall clock: a missed deadline.
                self.late_ticks += 1;
            }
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
    fn wait_tick(&mut self) -> Result<Tick, HalError> {
        let input = self.input();
        let mut tick = Tick::default();
        let (mut tgp, mut fp) = (ImuAccumulator::default(), ImuAccumulator::default());
        for _ in 0..self.steps_per_tick {
            let out = *self.world.step(&input)?;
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
