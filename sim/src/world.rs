//! [`World`]: the whole simulated vehicle and its surroundings, stepped in lockstep.
//! (A little over ~600 lines: one step's order — plant, contacts, sensors, truth — in one place.)
//!
//! The raw pipeline ([`Model`] + [`rk4_step`]) knows only rigid bodies
//! and applied wrenches; `World` adds everything a flight stack meets: motor lag and thrust
//! limits, the servo actuators and linkage, the joint's hard stops, ground contact on a sloped
//! plane, drag and wind, the battery, and the sensors. It costs about a quarter more per step
//! than the raw model (one extra evaluation for the accelerations the IMUs measure and the joint
//! reaction force). Same parameters and seed → the same bits.

use crate::dynamics::{Accelerations, JointModel, Model, UkSolver, Wrenches};
use crate::environment::{ContactParams, Contacts, GroundPlane, Wind, WindParams};
use crate::integrator::{rk4_step, rk4_step_from};
use crate::linkage::{HornAngles, Linkage, Pair};
use crate::math::{Mat3, Vec3, euler_zyx};
use crate::power::Battery;
use crate::rng::Rng;
use crate::sensors::{SensorOutputs, SensorSuite};
use crate::servo::{ServoActuator, ServoCommand};
use crate::state::{Kinematics, Part, State};
use crate::truth::{BodyTruth, JointTruth, ServoTruth, Truth};
use nalgebra::Matrix2;

/// Where the vehicle starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// Standing on its landing gear on the ground plane at a horizontal position, the FP aligned
    /// with the slope; `tgp_level`: the joint set so the TGP is level (else joint centred).
    OnGround {
        /// North, m.
        north: f64,
        /// East, m.
        east: f64,
        /// Heading, rad.
        yaw: f64,
        /// Level the TGP with the joint (the slope take-off), else centre the joint.
        tgp_level: bool,
    },
    /// At rest at a pose: FP COM position (NED), FP Euler angles and joint angles (roll, pitch).
    Pose {
        /// FP COM, NED, m.
        fp_position: Vec3,
        /// FP ZYX Euler angles, rad.
        fp_euler: Vec3,
        /// Joint angles (roll, pitch), rad.
        joint: Pair,
    },
}

/// World settings. Presets: [`WorldParams::default`] (everything on, level ground),
/// [`WorldParams::free_flight`] (no ground).
#[derive(Debug, Clone, PartialEq)]
pub struct WorldParams {
    /// Physics step, s.
    pub dt: f64,
    /// Seed of every noise stream.
    pub seed: u64,
    /// Rotational joint constraint.
    pub joint_model: JointModel,
    /// U-K solution path.
    pub solver: UkSolver,
    /// Baumgarte rate, 1/s.
    pub baumgarte: f64,
    /// The ground, or none (free flight).
    pub ground: Option<GroundPlane>,
    /// Wind.
    pub wind: WindParams,
    /// Linear aerodynamic drag on.
    pub drag: bool,
    /// Altitude above mean sea level of the NED origin, m (barometer).
    pub origin_altitude: f64,
    /// Initial placement.
    pub start: Start,
    /// Where the fuselage's centre of mass really is, from where the vehicle description puts
    /// it, FP frame, m (a mis-loaded fuselage: a payload off-centre). The joint, the landing
    /// gear and the FP's sensors stay where they are on the airframe; the flight software
    /// does not know of it. At most 0.2 m.
    pub fp_com_offset: Vec3,
}

impl Default for WorldParams {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            seed: 0,
            joint_model: JointModel::Cardan,
            solver: UkSolver::FullRank,
            baumgarte: 20.0,
            ground: Some(GroundPlane::default()),
            wind: WindParams::default(),
            drag: true,
            origin_altitude: 0.0,
            start: Start::OnGround {
                north: 0.0,
                east: 0.0,
                yaw: 0.0,
                tgp_level: false,
            },
            fp_com_offset: Vec3::zeros(),
        }
    }
}

impl WorldParams {
    /// No ground, starting level at rest with the FP COM at `fp_position`.
    pub fn free_flight(fp_position: Vec3) -> Self {
        Self {
            ground: None,
            start: Start::Pose {
                fp_position,
                fp_euler: Vec3::zeros(),
                joint: Pair::zeros(),
            },
            ..Self::default()
        }
    }
}

/// Why the world cannot be built or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A parameter is out of its domain.
    #[error("invalid world parameter `{name}`: {reason}")]
    InvalidParam {
        /// The parameter.
        name: &'static str,
        /// Why.
        reason: String,
    },
    /// The state left the domain of the model (non-finite, or a part at ±90° pitch where the
    /// Euler-angle coordinates are singular).
    #[error("simulation diverged at t = {t:.3} s: {reason}")]
    Diverged {
        /// Time, s.
        t: f64,
        /// What happened.
        reason: String,
    },
}

/// Actuator inputs for one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Input {
    /// Commanded rotor thrusts, N (clamped to the rotor limits; non-finite → minimum).
    pub thrust: [f64; 4],
    /// The servos' command.
    pub servo: ServoCommand,
}

/// Everything that does not change while stepping.
#[derive(Debug, Clone)]
struct Plant {
    vehicle: t3_config::Vehicle,
    model: Model,
    linkage: Linkage,
    servo: ServoActuator,
    travel: Pair,
    /// The sines of the travel.
    travel_sin: Pair,
    drag: bool,
}

/// Outputs of the force model that truth reports.
#[derive(Debug, Clone, Copy, Default)]
struct ForceReport {
    servo: ServoTruth,
    servo_on_fp: Pair,
    stop_on_fp: Pair,
}

/// What an evaluation's joint torques depend on besides the servo command: the joint's state
/// and the linkage solved there. Kept from the truth's evaluation, it makes the next step's
/// first stage under a new servo command without a second kinematics, linkage or force model.
#[derive(Debug, Clone, Copy, Default)]
struct JointState {
    /// Joint rates, rad/s.
    xd: Pair,
    /// The hard stops' generalised torques.
    stop: Pair,
    /// The linkage's solution: horn angles and `J⁻¹` (`None` where `J` is singular); `None`
    /// beyond the linkage's reach.
    linkage: Option<(HornAngles, Option<Matrix2<f64>>)>,
}

impl Plant {
    /// Every applied wrench at one evaluation.
    fn wrenches(
        &self,
        kin: &Kinematics,
        thrust: &[f64; 4],
        input: &Input,
        wind: &Vec3,
        contacts: Option<&Contacts>,
        report: bool,
    ) -> (Wrenches, ForceReport) {
        let base = self.base_wrenches(kin, thrust, wind, contacts);
        let joint = self.joint_state(kin);
        self.with_joint(kin, base, &joint, input, report)
    }

    /// The wrenches of everything but the joint's torques: gravity, rotors, drag, contacts.
    fn base_wrenches(
        &self,
        kin: &Kinematics,
        thrust: &[f64; 4],
        wind: &Vec3,
        contacts: Option<&Contacts>,
    ) -> Wrenches {
        let v = &self.vehicle;
        let mut w = Wrenches::default();
        w.add_gravity(&self.model);
        w.add_rotors(kin, v.rotors.arm, v.rotors.yaw_moment_coeff, thrust);
        if self.drag {
            let a = &v.aero;
            w.tgp.force -= (kin.tgp.v - wind) * a.drag_tgp;
            w.fp.force -= (kin.fp.v - wind) * a.drag_fp;
            w.tgp.torque -= kin.tgp.omega * a.angular_drag;
            w.fp.torque -= kin.fp.omega * a.angular_drag;
        }
        if let Some(c) = contacts {
            c.add_forces(kin, &mut w);
        }
        w
    }

    /// The joint's state: hard stops and servos act as generalised torques Q on the Cardan
    /// angles. The angles' sines and cosines come from the relative rotation
    /// `R_fᵀ·R_t = Ry(pitch)·Rx(roll)` (what `cardan_angles` takes the angles of); an angle
    /// itself is taken only where a stop may act, or for the truth.
    fn joint_state(&self, kin: &Kinematics) -> JointState {
        let v = &self.vehicle;
        let rel = kin.fp.r.transpose() * kin.tgp.r;
        // Each pair is a sine and a cosine up to rounding (entries of a rotation), so its norm
        // is within an ulp of 1: `sqrt` of the sum of squares needs none of `hypot`'s scaling
        // against overflow (which was 1.5 % of a lockstep run).
        let unit = |s: f64, c: f64| {
            let inv = 1.0 / (s * s + c * c).sqrt();
            [s * inv, c * inv]
        };
        let sc = [
            unit(-rel[(1, 2)], rel[(1, 1)]),
            unit(-rel[(2, 0)], rel[(0, 0)]),
        ];
        let jr = kin.joint_rates();
        let xd = Pair::new(jr.roll, jr.pitch);
        let (k, c) = (v.joint.stop_stiffness, v.joint.stop_damping);
        let stop = Pair::from_fn(|i, _| {
            // |x| > travel (< 90°) only where |sin x| > sin(travel) or cos x < 0.
            if sc[i][1] >= 0.0 && sc[i][0].abs() <= self.travel_sin[i] {
                return 0.0;
            }
            let x = sc[i][0].atan2(sc[i][1]);
            let over = x.abs() - self.travel[i];
            if over > 0.0 {
                let s = x.signum();
                // spring–damper pushing back, never pulling toward the stop
                (-(k * over + c * xd[i] * s)).min(0.0) * s
            } else {
                0.0
            }
        });
        let linkage = self.linkage.solve_inverse_at(sc[0], sc[1]);
        JointState { xd, stop, linkage }
    }

    /// `base` with the joint's torques under `input`'s servo command; the torque on the FP about
    /// each axis is −Q, the TGP receives +Q.
    fn with_joint(
        &self,
        kin: &Kinematics,
        mut w: Wrenches,
        joint: &JointState,
        input: &Input,
        report: bool,
    ) -> (Wrenches, ForceReport) {
        let mut rep = ForceReport::default();
        let servo_q = match input.servo {
            ServoCommand::JointTorque(tau_on_fp) => -tau_on_fp,
            ref cmd => match &joint.linkage {
                Some((horns, jac_inv)) => {
                    let beta_dot = jac_inv.map(|m| m * joint.xd).unwrap_or_else(Pair::zeros);
                    // The shaft angles only where they are used: a position command, the truth.
                    let beta = if report || matches!(cmd, ServoCommand::ShaftAngle(_)) {
                        horns.beta()
                    } else {
                        Pair::zeros()
                    };
                    let tau = self
                        .servo
                        .shaft_torque(cmd, &beta, &beta_dot)
                        .unwrap_or_else(Pair::zeros);
                    rep.servo = ServoTruth {
                        shaft_angle: beta,
                        shaft_rate: beta_dot,
                        shaft_torque: tau,
                    };
                    // Q = J⁻ᵀ·τ (the inverse of the transpose is the transpose of the inverse,
                    // to the bit, for a 2×2).
                    jac_inv
                        .map(|m| m.transpose() * tau)
                        .unwrap_or_else(Pair::zeros)
                }
                // Beyond the linkage's reach the tie rods bind: no servo torque.
                None => Pair::zeros(),
            },
        };
        rep.servo_on_fp = -servo_q;
        rep.stop_on_fp = -joint.stop;
        let total = servo_q + joint.stop;
        w.add_joint_torque(kin, -total[0], -total[1]);
        (w, rep)
    }
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct World {
    params: WorldParams,
    plant: Plant,
    state: State,
    thrust: [f64; 4],
    contacts: Option<Contacts>,
    wind: Wind,
    battery: Battery,
    sensors: SensorSuite,
    step: u64,
    t: f64,
    truth: Truth,
    outputs: SensorOutputs,
    /// What [`compute_truth`](Self::compute_truth) evaluated at the current state: the first
    /// RK4 stage of the next step (the thrust at τ = 0 is the lagged thrust, whatever the
    /// command). Under the same servo command its accelerations are that stage; under another,
    /// its kinematics, forces and linkage give the stage with only the joint torques and the
    /// accelerations made again — to the bit what a fresh evaluation gives.
    k1: Option<FirstStage>,
}

/// The truth's evaluation, kept for the next step's first stage (see [`World`]'s `k1`).
#[derive(Debug, Clone, Copy)]
struct FirstStage {
    servo: ServoCommand,
    acc: Accelerations,
    kin: Kinematics,
    base: Wrenches,
    joint: JointState,
}

impl World {
    /// A world for `vehicle` (already validated by `t3-config`) with `params`.
    pub fn new(vehicle: &t3_config::Vehicle, params: WorldParams) -> Result<Self, SimError> {
        if !(params.dt > 0.0 && params.dt <= 0.01) {
            return Err(SimError::InvalidParam {
                name: "dt",
                reason: format!("must lie in (0, 0.01] s, got {}", params.dt),
            });
        }
        if let Some(g) = params.ground.as_ref().filter(|g| {
            !(g.slope.is_finite()
                && g.slope.abs() < 1.2
                && g.z.is_finite()
                && g.downhill.is_finite())
        }) {
            return Err(SimError::InvalidParam {
                name: "ground",
                reason: format!("slope must be finite and below 68°: {g:?}"),
            });
        }
        let d = params.fp_com_offset;
        if !(d.iter().all(|x| x.is_finite()) && d.norm() <= 0.2) {
            return Err(SimError::InvalidParam {
                name: "fp_com_offset",
                reason: format!("must be finite and at most 0.2 m, got {:?}", d.as_slice()),
            });
        }
        // The FP's centre of mass moved by d: everything fixed to the fuselage and placed from
        // its centre of mass (the joint, the landing gear, the FP's IMU and GNSS antenna) is
        // d nearer it.
        let shifted;
        let vehicle = if d == Vec3::zeros() {
            vehicle
        } else {
            let mut v = vehicle.clone();
            let sub = |p: &mut [f64; 3]| (0..3).for_each(|i| p[i] -= d[i]);
            v.landing_gear.points.iter_mut().for_each(sub);
            sub(&mut v.sensors.imu_fp.position);
            sub(&mut v.sensors.gps.position);
            shifted = v;
            &shifted
        };
        let mut model = Model::from_vehicle(vehicle);
        model.r_f -= d;
        model.joint_model = params.joint_model;
        model.solver = params.solver;
        model.baumgarte = params.baumgarte;
        let plant = Plant {
            linkage: Linkage::from_vehicle(vehicle),
            servo: ServoActuator::from_vehicle(vehicle),
            travel: Pair::new(
                vehicle.joint.roll_travel_deg.to_radians(),
                vehicle.joint.pitch_travel_deg.to_radians(),
            ),
            travel_sin: Pair::new(
                vehicle.joint.roll_travel_deg.to_radians().sin(),
                vehicle.joint.pitch_travel_deg.to_radians().sin(),
            ),
            drag: params.drag,
            vehicle: vehicle.clone(),
            model,
        };
        let contacts = params.ground.map(|g| {
            let lg = &vehicle.landing_gear;
            let tip =
                (vehicle.rotors.arm + vehicle.rotors.prop_radius) * std::f64::consts::FRAC_1_SQRT_2;
            let gear = lg.points.iter().map(|p| (Part::Fp, Vec3::from(*p)));
            let tips = [(1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0)]
                .into_iter()
                .map(move |(x, y)| (Part::Tgp, Vec3::new(x * tip, y * tip, 0.0)));
            Contacts::new(
                g,
                ContactParams {
                    stiffness: lg.stiffness,
                    damping: lg.damping,
                    friction: lg.friction,
                    tangential_stiffness: lg.tangential_stiffness,
                    tangential_damping: lg.tangential_damping,
                },
                gear.chain(tips),
            )
        });
        let state = initial_state(vehicle, &plant.model, &params)?;
        let thrust = [vehicle.rotors.min_thrust; 4];
        let mut world = Self {
            wind: Wind::new(params.wind, Rng::stream(params.seed, 100)),
            battery: Battery::new(vehicle),
            sensors: SensorSuite::new(vehicle, params.dt, params.seed, params.origin_altitude),
            plant,
            state,
            thrust,
            contacts,
            step: 0,
            t: 0.0,
            truth: placeholder_truth(),
            outputs: SensorOutputs::default(),
            k1: None,
            params,
        };
        world.compute_truth(&Input::default(), None);
        Ok(world)
    }

    /// Advances the world by one physics step under `input`, then samples the sensors.
    pub fn step(&mut self, input: &Input) -> Result<&SensorOutputs, SimError> {
        let r = &self.plant.vehicle.rotors;
        let cmd = input.thrust.map(|f| {
            if f.is_finite() {
                f.clamp(r.min_thrust, r.max_thrust)
            } else {
                r.min_thrust
            }
        });
        let dt = self.params.dt;
        let tc = r.time_constant;
        let f0 = self.thrust;
        let thrust_at = |tau: f64| -> [f64; 4] {
            if tc <= 0.0 {
                return cmd;
            }
            if tau == 0.0 {
                return f0; // exactly the thrust compute_truth saw, so its k1 can be reused
            }
            let e = (-tau / tc).exp();
            [0, 1, 2, 3].map(|i| cmd[i] + (f0[i] - cmd[i]) * e)
        };
        let wind = self.wind.velocity();
        let plant = &self.plant;
        let contacts = self.contacts.as_ref();
        let forces = |tau, _: &State, kin: &Kinematics| {
            plant
                .wrenches(kin, &thrust_at(tau), input, &wind, contacts, false)
                .0
        };
        let next = match self.k1.as_ref() {
            Some(first) if tc > 0.0 => {
                let k1 = if first.servo == input.servo {
                    first.acc
                } else {
                    let (w, _) =
                        plant.with_joint(&first.kin, first.base, &first.joint, input, false);
                    plant.model.accelerations(&self.state, &first.kin, &w)
                };
                rk4_step_from(&plant.model, &self.state, &first.kin, &k1, dt, forces)
            }
            _ => rk4_step(&plant.model, &self.state, dt, forces),
        };
        self.thrust = thrust_at(dt);
        self.state = next;
        self.step += 1;
        self.t = self.step as f64 * dt;
        self.check()?;
        self.compute_truth(input, Some(dt));
        self.sensors
            .sample_into(self.step, &self.truth, &mut self.outputs);
        Ok(&self.outputs)
    }

    fn check(&self) -> Result<(), SimError> {
        if !self
            .state
            .q
            .iter()
            .chain(self.state.qd.iter())
            .all(|x| x.is_finite())
        {
            return Err(SimError::Diverged {
                t: self.t,
                reason: "non-finite state".into(),
            });
        }
        // The Cardan joint model changes chart before a singularity (see `State`); the paper's
        // yaw constraint is written in the global Euler angles and keeps them.
        if self.plant.model.joint_model == JointModel::Cardan {
            return Ok(());
        }
        for (name, i) in [("TGP", 4), ("FP", 10)] {
            if self.state.q[i].abs() > 89f64.to_radians() {
                return Err(SimError::Diverged {
                    t: self.t,
                    reason: format!(
                        "{name} pitch {:.1}° reached the Euler-angle singularity",
                        self.state.q[i].to_degrees()
                    ),
                });
            }
        }
        Ok(())
    }

    /// The truth of the present state under `input`, and the next step's first stage. After a
    /// step of `dt` (`Some`), the contacts' anchors, the wind and the battery move on first.
    /// One kinematics of the state serves the anchors and the truth's evaluation; it is made
    /// where the first stage keeps it.
    fn compute_truth(&mut self, input: &Input, dt: Option<f64>) {
        let first = self.k1.insert(FirstStage {
            servo: input.servo,
            acc: Accelerations::default(),
            kin: Kinematics::new(&self.state),
            base: Wrenches::default(),
            joint: JointState::default(),
        });
        if let Some(c) = self.contacts.as_mut() {
            c.update_anchors(&first.kin);
        }
        if let Some(dt) = dt {
            self.wind.step(dt);
            self.battery.step(&self.thrust, dt);
        }
        Self::truth_into(
            &self.plant,
            &self.state,
            self.t,
            self.thrust,
            &self.wind,
            &self.battery,
            self.contacts.as_ref(),
            input,
            first,
            &mut self.truth,
        );
    }

    /// The truth at `state` (kinematics `first.kin`) under `input`, into `truth`; the
    /// evaluation's forces, joint state and accelerations into `first`, the next step's first
    /// stage. Written in place: the truth and the stage are some hundred bytes each.
    #[allow(clippy::too_many_arguments)]
    fn truth_into(
        plant: &Plant,
        state: &State,
        t: f64,
        thrust: [f64; 4],
        wind: &Wind,
        battery: &Battery,
        contacts: Option<&Contacts>,
        input: &Input,
        first: &mut FirstStage,
        truth: &mut Truth,
    ) {
        let wind = wind.velocity();
        let kin = &first.kin;
        first.servo = input.servo;
        first.base = plant.base_wrenches(kin, &thrust, &wind, contacts);
        first.joint = plant.joint_state(kin);
        let (wrenches, report) = plant.with_joint(kin, first.base, &first.joint, input, true);
        first.acc = plant.model.accelerations(state, kin, &wrenches);
        let acc = &first.acc;
        let body = |part: Part, out: &mut BodyTruth| {
            let b = kin.part(part);
            let o = part.offset();
            let qdd = &acc.qdd;
            let euler_acc = Vec3::new(qdd[o + 3], qdd[o + 4], qdd[o + 5]);
            *out = BodyTruth {
                position_ned: b.p,
                velocity_ned: b.v,
                acceleration_ned: Vec3::new(qdd[o], qdd[o + 1], qdd[o + 2]),
                rotation: b.r,
                euler: state.euler(part),
                rates_frd: b.omega,
                angular_acceleration_frd: b.w * euler_acc + b.w_dot_rate,
            };
        };
        body(Part::Tgp, &mut truth.tgp);
        body(Part::Fp, &mut truth.fp);
        let c = plant.model.constraint(kin);
        truth.t = t;
        truth.joint = JointTruth {
            angles: kin.joint_angles(),
            rates: kin.joint_rates(),
            reaction: plant.model.joint_reaction(kin, &acc.lambda),
            servo_torque_on_fp: report.servo_on_fp,
            stop_torque_on_fp: report.stop_on_fp,
        };
        truth.servo = report.servo;
        truth.motor_thrust = thrust;
        truth.battery = battery.truth();
        truth.wind_ned = wind;
        truth.residual_point = c.fixed_rows::<3>(0).norm();
        truth.residual_rotation = c[3];
        truth.ground_load = contacts.map(|c| c.load(kin)).unwrap_or((0.0, 0));
    }

    /// Simulation time, s.
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }
    /// The parameters.
    pub fn params(&self) -> &WorldParams {
        &self.params
    }
    /// The vehicle.
    pub fn vehicle(&self) -> &t3_config::Vehicle {
        &self.plant.vehicle
    }
    /// The rigid-body model.
    pub fn model(&self) -> &Model {
        &self.plant.model
    }
    /// The linkage.
    pub fn linkage(&self) -> &Linkage {
        &self.plant.linkage
    }
    /// The generalised state.
    pub fn state(&self) -> &State {
        &self.state
    }
    /// Ground truth after the last step.
    pub fn truth(&self) -> &Truth {
        &self.truth
    }
    /// The wind, to change it while flying (gusts in scenarios).
    pub fn wind_mut(&mut self) -> &mut Wind {
        self.k1 = None; // the wind enters the forces
        &mut self.wind
    }
    /// The battery, to change its charge (fault injection: a pack that is nearly empty).
    pub fn battery_mut(&mut self) -> &mut Battery {
        &mut self.battery
    }
    /// The sensor models (their hidden state, e.g. IMU biases, for estimator tests).
    pub fn sensor_suite(&self) -> &SensorSuite {
        &self.sensors
    }
    /// Sensor samples of the last step.
    pub fn sensors(&self) -> &SensorOutputs {
        &self.outputs
    }
}

/// The state the parameters ask for.
fn initial_state(
    vehicle: &t3_config::Vehicle,
    model: &Model,
    params: &WorldParams,
) -> Result<State, SimError> {
    match params.start {
        Start::Pose {
            fp_position,
            fp_euler,
            joint,
        } => Ok(model.state_at_rest(fp_position, fp_euler, joint[0], joint[1])),
        Start::OnGround {
            north,
            east,
            yaw,
            tgp_level,
        } => {
            let g = params.ground.ok_or(SimError::InvalidParam {
                name: "start",
                reason: "OnGround needs a ground plane".into(),
            })?;
            let n = g.normal();
            // FP frame aligned with the slope: z into the ground, x along the heading.
            let z_b = -n;
            let heading = Vec3::new(yaw.cos(), yaw.sin(), 0.0);
            let x_b = (heading - z_b * z_b.dot(&heading)).normalize();
            let y_b = z_b.cross(&x_b);
            let r_f = Mat3::from_columns(&[x_b, y_b, z_b]);
            let fp_euler = euler_zyx(&r_f);
            let (roll, pitch) = if tgp_level {
                // R_rel·e_z = R_fᵀ·e_z with R_rel = Ry(θ)·Rx(φ): (cφ·sθ, −sφ, cφ·cθ)
                let w = r_f.transpose() * Vec3::z();
                let roll = (-w[1]).clamp(-1.0, 1.0).asin();
                let pitch = w[0].atan2(w[2]);
                (roll, pitch)
            } else {
                (0.0, 0.0)
            };
            // Rest on the lowest gear point, pre-compressed by the static load.
            let lg = &vehicle.landing_gear;
            let k_total = lg.stiffness * lg.points.len().max(1) as f64;
            let sink = if k_total > 0.0 {
                vehicle.total_mass() * vehicle.gravity * g.slope.cos() / k_total
            } else {
                0.0
            };
            let ground_point = Vec3::new(north, east, g.z_at(north, east));
            let lowest = lg
                .points
                .iter()
                .map(|p| n.dot(&(r_f * Vec3::from(*p))))
                .fold(f64::INFINITY, f64::min);
            let lowest = if lowest.is_finite() { lowest } else { 0.0 };
            // height of the gear point above the plane = n·(p_f + R_f·r) − n·ground = −sink
            let p_f = ground_point + n * (-sink - lowest);
            Ok(model.state_at_rest(p_f, fp_euler, roll, pitch))
        }
    }
}

fn placeholder_truth() -> Truth {
    let body = BodyTruth {
        position_ned: Vec3::zeros(),
        velocity_ned: Vec3::zeros(),
        acceleration_ned: Vec3::zeros(),
        rotation: Mat3::identity(),
        euler: Vec3::zeros(),
        rates_frd: Vec3::zeros(),
        angular_acceleration_frd: Vec3::zeros(),
    };
    Truth {
        t: 0.0,
        tgp: body,
        fp: body,
        joint: JointTruth::default(),
        servo: ServoTruth::default(),
        motor_thrust: [0.0; 4],
        battery: Default::default(),
        wind_ned: Vec3::zeros(),
        residual_point: 0.0,
        residual_rotation: 0.0,
        ground_load: (0.0, 0),
    }
}
