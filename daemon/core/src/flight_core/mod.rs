//! [`FlightCore`]: one tick of estimation and control, from a HAL [`Tick`] to an
//! [`ActuatorCommand`].

use nalgebra::{Matrix3, UnitQuaternion, Vector2, Vector3};
use t3_hal::geo::{GeoPoint, LocalFrame};
use t3_hal::types::{ActuatorCommand, ServoOutput, Tick, Timestamp};
use t3_sim::linkage::Linkage;

use super::allocation::{Allocation, ForceEstimate, Mixer, MixerOutput, allocate, estimate_forces};
use super::attitude_control::{AttitudeControlParams, AttitudeController, AttitudeSetpoint};
use super::attitude_estimator::{AttitudeEstimator, AttitudeEstimatorParams, HeadingReference};
use super::ekf::{Ekf, EkfParams};
use super::position_control::{
    PositionControlParams, PositionController, PositionSetpoint, ThrustSetpoint,
};

mod access;
mod servo;
mod types;

pub use types::{
    CoreStatus, Estimate, FuselageMode, ImuCalibration, JointTracking, POSTURE_MARGIN, ServoMode,
};

type V3 = Vector3<f64>;
type M3 = Matrix3<f64>;

/// The flight core.
#[derive(Debug, Clone)]
pub struct FlightCore {
    fuselage: FuselageMode,
    servo_mode: ServoMode,
    m_f: f64,
    l_uf: f64,
    l_ut: f64,
    gravity: f64,
    max_thrust: f64,
    min_thrust: f64,
    servo_kp: f64,
    servo_kd: f64,
    servo_stall: f64,
    /// Position servo mode: the last shaft goal (before feed-forwards) and when it was set.
    servo_goal: Option<(Timestamp, Vector2<f64>)>,
    /// Its rate, low-passed (τ 10 ms), rad/s: fed forward through the servo's damping.
    servo_goal_rate: Vector2<f64>,
    field_yaw: f64,
    linkage: Linkage,
    mixer: Mixer,
    att_tgp: AttitudeEstimator,
    ekf: Ekf,
    frame: Option<LocalFrame>,
    origin_alt: f64,
    joint: Vector2<f64>,
    joint_measured: bool,
    mag_count: u64,
    gnss_antenna: V3,
    accel_fp: V3,
    pos_ctrl: PositionController,
    tgp_ctrl: AttitudeController,
    tgp_follow_ctrl: AttitudeController,
    fp_ctrl: AttitudeController,
    last: Option<Timestamp>,
    saturated: [bool; 3],
    thrust_saturated: bool,
    thrust_limit: Option<f64>,
    status: CoreStatus,
    /// An IMU the failsafe monitor found failed: the other stands in for it through the joint.
    failed_imu: Option<t3_hal::types::Part>,
    /// The IMUs' calibration (parameters).
    imu_cal: ImuCalibration,
    /// The servos failed: no joint angles are trusted.
    servo_failed: bool,
    /// The servo and fuselage modes before a servo failure (restored when it is cleared).
    before_servo_failure: Option<(ServoMode, FuselageMode)>,
    /// The joint's travel (roll, pitch), rad.
    joint_travel: Vector2<f64>,
    /// The thrust part's tilt rate (body roll and pitch rates, not yaw), low-passed over
    /// [`TILT_RATE_TAU`], rad/s.
    tgp_tilt_rate: f64,
    /// Joint rates (roll, pitch), rad/s, filtered from the servo feedback, and the feedback's
    /// last time.
    joint_rate: Vector2<f64>,
    joint_at: Option<Timestamp>,
}

/// The part of the servo's configured damping (`servos.damping`) that position servo mode
/// cancels by feeding the shaft goal's rate forward. Cancelling more than the servo has is
/// negative damping (the thrust part oscillates by ±20° if the servo is twice as stiff as
/// configured with the same damping); cancelling none leaves a drag that lets the position loop
/// swing the thrust part by ±4°. At 0.6, measured in lockstep over seeds
/// (`daemon/tests/posture_position.rs`): the configured servo, one twice as stiff and one five
/// times as stiff with three times the damping all hold a posture within ±2.2°; a servo with
/// twice the configured damping swings by up to ±11° (the vehicle file must describe it).
pub const DAMPING_FF: f64 = 0.6;

/// The time constant of [`JointTracking::tgp_rate`]'s low-pass, s: a TGP rocking to and fro
/// (stick reversals) turns fast on average, though its rate passes through zero.
pub const TILT_RATE_TAU: f64 = 0.2;

/// A gyro beyond this is implausible for this airframe, rad/s (≈ 1400 °/s).
pub const GYRO_MAX: f64 = 25.0;
/// A specific force beyond this is implausible, m/s² (≈ 30 g: beyond a ±16 g sensor's range,
/// above the spikes of a hard touchdown).
pub const ACCEL_MAX: f64 = 300.0;

/// Could an airframe have produced this IMU sample (finite, within [`GYRO_MAX`] and
/// [`ACCEL_MAX`])? The core drops the others; the failsafe monitor counts them.
pub fn imu_plausible(s: &t3_hal::types::ImuSample) -> bool {
    s.gyro_frd
        .iter()
        .chain(s.accel_frd.iter())
        .all(|x| x.is_finite())
        && s.gyro_frd.norm() <= GYRO_MAX
        && s.accel_frd.norm() <= ACCEL_MAX
}

/// Does a tick carry an IMU sample no airframe could produce?
fn tick_has_wild_imu(tick: &Tick) -> bool {
    [tick.imu_tgp, tick.imu_fp]
        .iter()
        .flatten()
        .any(|s| !imu_plausible(s))
}

impl FlightCore {
    /// A core for `vehicle`.
    pub fn new(
        vehicle: &t3_config::Vehicle,
        fuselage: FuselageMode,
        servo_mode: ServoMode,
    ) -> Self {
        let jt = V3::from(vehicle.tgp.inertia);
        let jf = V3::from(vehicle.fp.inertia);
        let mass = vehicle.total_mass();
        // The whole vehicle locked rigid, about its COM (follow mode).
        let d = vehicle.tgp.joint_offset + vehicle.fp.joint_offset;
        let (mt, mf) = (vehicle.tgp.mass, vehicle.fp.mass);
        let parallel = mt * mf / mass * d * d;
        let j_locked = V3::new(
            jt[0] + jf[0] + parallel,
            jt[1] + jf[1] + parallel,
            jt[2] + jf[2],
        );
        // The joint carries the FP's yaw: the TGP yaw loop turns both.
        let j_tgp = V3::new(jt[0], jt[1], jt[2] + jf[2]);
        let tgp = AttitudeControlParams {
            k_att: V3::new(6.0, 6.0, 3.0),
            k_rate: V3::new(18.0, 18.0, 8.0),
            k_rate_i: V3::new(6.0, 6.0, 2.0),
            rate_max: V3::new(4.0, 4.0, 1.5),
            i_max: V3::new(20.0, 20.0, 10.0),
            inertia: j_tgp,
        };
        let fp = AttitudeControlParams {
            k_att: V3::new(20.0, 20.0, 0.0),
            k_rate: V3::new(70.0, 70.0, 0.0),
            k_rate_i: V3::new(60.0, 60.0, 0.0),
            rate_max: V3::new(4.0, 4.0, 1.0),
            i_max: V3::new(30.0, 30.0, 0.0),
            inertia: jf,
        };
        let follow = AttitudeControlParams {
            inertia: j_locked,
            ..tgp
        };
        let field = vehicle.sensors.mag.field_ned;
        Self {
            fuselage,
            servo_mode,
            m_f: mf,
            l_uf: vehicle.fp.joint_offset,
            l_ut: vehicle.tgp.joint_offset,
            gravity: vehicle.gravity,
            max_thrust: vehicle.rotors.max_thrust,
            min_thrust: vehicle.rotors.min_thrust,
            servo_kp: vehicle.servos.position_gain,
            servo_kd: vehicle.servos.damping,
            servo_stall: vehicle.servos.stall_torque,
            servo_goal: None,
            servo_goal_rate: Vector2::zeros(),
            field_yaw: field[1].atan2(field[0]),
            linkage: Linkage::from_vehicle(vehicle),
            mixer: Mixer::from_vehicle(vehicle),
            att_tgp: AttitudeEstimator::new(AttitudeEstimatorParams::default()),
            ekf: Ekf::new(
                EkfParams {
                    gyro_noise: vehicle.sensors.imu_fp.gyro_noise_density.max(1e-5),
                    accel_noise: vehicle.sensors.imu_fp.accel_noise_density.max(1e-4),
                    gyro_bias_walk: vehicle.sensors.imu_fp.gyro_bias_walk.max(1e-6),
                    accel_bias_walk: vehicle.sensors.imu_fp.accel_bias_walk.max(1e-5),
                    gyro_bias_init: vehicle.sensors.imu_fp.gyro_bias_initial.max(1e-3),
                    accel_bias_init: vehicle.sensors.imu_fp.accel_bias_initial.max(1e-3),
                    ..EkfParams::default()
                },
                vehicle.gravity,
            ),
            frame: None,
            origin_alt: 0.0,
            joint: Vector2::zeros(),
            accel_fp: V3::new(0.0, 0.0, -vehicle.gravity),
            joint_measured: false,
            mag_count: 0,
            gnss_antenna: V3::from(vehicle.sensors.gps.position),
            pos_ctrl: PositionController::new(PositionControlParams {
                k_pos: [1.5, 1.5],
                k_vel: [4.0, 4.0],
                k_vel_i: [2.5, 1.5],
                vel_max: [6.0, 2.5],
                tilt_max: 40f64.to_radians(),
                thrust_min: 0.5,
                thrust_max: 4.0 * vehicle.rotors.max_thrust,
                mass,
                gravity: vehicle.gravity,
            }),
            tgp_ctrl: AttitudeController::new(tgp),
            tgp_follow_ctrl: AttitudeController::new(follow),
            fp_ctrl: AttitudeController::new(fp),
            last: None,
            saturated: [false; 3],
            thrust_saturated: false,
            thrust_limit: None,
            failed_imu: None,
            imu_cal: ImuCalibration::default(),
            servo_failed: false,
            before_servo_failure: None,
            joint_travel: Vector2::new(
                vehicle.joint.roll_travel_deg.to_radians(),
                vehicle.joint.pitch_travel_deg.to_radians(),
            ),
            joint_rate: Vector2::zeros(),
            tgp_tilt_rate: 0.0,
            joint_at: None,
            status: CoreStatus::default(),
        }
    }

    /// The joint's rotation from the TGP frame to the FP frame.
    fn joint_rotation(&self) -> nalgebra::Rotation3<f64> {
        // `Ry(pitch)·Rx(roll)` written out: two `sin_cos` instead of the six of two
        // `from_euler_angles` (their other terms are products with exact zeros and ones, so
        // the entries are the same bits).
        let (sr, cr) = self.joint[0].sin_cos();
        let (sp, cp) = self.joint[1].sin_cos();
        nalgebra::Rotation3::from_matrix_unchecked(M3::new(
            cp,
            sp * sr,
            sp * cr,
            0.0,
            cr,
            -sr,
            -sp,
            cp * sr,
            cp * cr,
        ))
    }

    /// The tick as the estimators use it: a failed IMU's sample replaced by the other's, rotated
    /// through the joint (the joint's own rates and the lever arm between the parts neglected —
    /// enough to keep the vehicle level while it lands).
    fn substitute_imu(&self, tick: &Tick) -> Tick {
        use t3_hal::types::Part;
        let mut tick = *tick;
        let was = (tick.imu_tgp.is_some(), tick.imu_fp.is_some());
        // A sample no airframe could produce is dropped before it reaches an estimator (the
        // failsafe monitor declares the IMU failed when that goes on).
        tick.imu_tgp = tick.imu_tgp.filter(imu_plausible);
        tick.imu_fp = tick.imu_fp.filter(imu_plausible);
        // Declared failed, or dropped just now as implausible: the other stands in.
        let failed = self.failed_imu.or(match (tick.imu_tgp, tick.imu_fp) {
            (Some(_), None) if was.1 => Some(Part::Fp),
            (None, Some(_)) if was.0 => Some(Part::Tgp),
            _ => None,
        });
        let r = self.joint_rotation();
        // The TGP's rotation relative to the FP, FP frame: pitch about the FP's y axis, roll
        // about the TGP's x axis carried through the pitch.
        let rel = V3::y() * self.joint_rate[1]
            + nalgebra::Rotation3::from_euler_angles(0.0, self.joint[1], 0.0)
                * (V3::x() * self.joint_rate[0]);
        match failed {
            Some(Part::Fp) => {
                tick.imu_fp = tick.imu_tgp.filter(|_| self.joint_measured).map(|s| {
                    t3_hal::types::ImuSample {
                        // The TGP's raw rates: the filter's bias states, restarted at the
                        // TGP gyro's bias when the FP IMU was declared failed
                        // ([`Ekf::switch_imu`]), learn it from here on. (Taking them
                        // corrected by the TGP estimator's bias, which is learned against the
                        // filter's own attitude, closed a loop that counted the bias twice:
                        // measured, a degree of tilt in four seconds and a divergence reset.)
                        gyro_frd: r * s.gyro_frd - rel,
                        accel_frd: r * s.accel_frd,
                        ..s
                    }
                });
            }
            Some(Part::Tgp) => {
                tick.imu_tgp =
                    tick.imu_fp
                        .filter(|_| self.joint_measured)
                        .map(|s| t3_hal::types::ImuSample {
                            gyro_frd: r.transpose() * (s.gyro_frd - self.ekf.gyro_bias() + rel),
                            accel_frd: r.transpose() * s.accel_frd,
                            ..s
                        });
            }
            None => {}
        }
        tick
    }

    fn estimate_tick(&mut self, tick: &Tick, dt: f64) {
        let t = tick.now.as_secs_f64();
        let calibrated = self.imu_cal.apply(tick);
        let tick = calibrated.as_ref().unwrap_or(tick);
        let substituted;
        let tick = if self.failed_imu.is_some() || tick_has_wild_imu(tick) {
            substituted = self.substitute_imu(tick);
            &substituted
        } else {
            tick
        };
        if let Some(imu) = tick.imu_fp {
            self.ekf.predict(t, &imu.gyro_frd, &imu.accel_frd, dt);
            self.accel_fp = imu.accel_frd - self.ekf.accel_bias();
        }
        if let Some(g) = tick.gnss {
            let frame = *self
                .frame
                .get_or_insert_with(|| LocalFrame::new(g.position));
            self.origin_alt = frame.origin().alt_m;
            // The antenna sits off the FP COM: move the fix to the COM (lever arm r_a in FP frame).
            let r_f = self.ekf.attitude();
            let lever = r_f * self.gnss_antenna;
            let p = frame.to_ned(&g.position);
            let p = [p[0] - lever[0], p[1] - lever[1], p[2] - lever[2]];
            let vel = g.velocity_ned - r_f * self.ekf.rates().cross(&self.gnss_antenna);
            self.ekf.fuse_gnss(
                g.t.as_secs_f64(),
                &V3::new(p[0], p[1], p[2]),
                &vel,
                g.h_acc,
                g.v_acc,
                g.s_acc,
            );
        }
        if let Some(b) = tick.baro
            && self.frame.is_some()
        {
            self.ekf.fuse_baro(b.altitude_m - self.origin_alt);
        }
        if let Some(m) = tick.mag {
            self.mag_count += 1;
            // A tenth of the samples: the heading noise is not white over a few milliseconds.
            if self.mag_count.is_multiple_of(10) {
                self.ekf.fuse_mag(&m.field_frd, self.field_yaw);
            }
        }
        if let Some(s) = tick.servo.filter(|_| !self.servo_failed)
            && let Ok(x) = self.linkage.forward_from(
                &Vector2::new(s.shaft_angle[0], s.shaft_angle[1]),
                &self.joint,
            )
        {
            if let Some(at) = self.joint_at {
                let h = s.t.secs_since(at);
                if h > 0.0 && h < 0.1 {
                    // Differentiated and low-passed (τ 10 ms): the joint's own rates.
                    let raw = (x - self.joint) / h;
                    let k = (h / 0.01).min(1.0);
                    self.joint_rate += (raw - self.joint_rate) * k;
                }
            }
            self.joint_at = Some(s.t);
            self.joint = x;
            self.joint_measured = true;
        }
        if let Some(imu) = tick.imu_tgp {
            if self.joint_measured {
                // The TGP attitude is the FP's carried through the measured joint angles; the TGP
                // gyro fills in between and its bias is estimated against that reference.
                let r_rel = self.joint_rotation();
                let q_ref = self.ekf.attitude() * UnitQuaternion::from_rotation_matrix(&r_rel);
                self.att_tgp
                    .update_with_reference(&imu.gyro_frd, dt, &q_ref, 5.0);
            } else {
                let heading = Some(HeadingReference {
                    yaw: self.ekf.attitude().euler_angles().2,
                });
                self.att_tgp.update(
                    &imu.gyro_frd,
                    &imu.accel_frd,
                    dt,
                    &self.ekf.acceleration(),
                    self.gravity,
                    heading,
                );
            }
        }
    }

    /// One tick. `setpoint`: the position setpoint while flying, `None` while disarmed.
    pub fn update(&mut self, tick: &Tick, setpoint: Option<&PositionSetpoint>) -> ActuatorCommand {
        let dt = self.last.map(|l| tick.now.secs_since(l)).unwrap_or(0.0);
        self.last = Some(tick.now);
        self.estimate_tick(tick, dt);
        self.status.now = tick.now;
        let Some(sp) = setpoint else {
            self.pos_ctrl.reset();
            self.tgp_ctrl.reset();
            self.tgp_follow_ctrl.reset();
            self.fp_ctrl.reset();
            self.servo_goal = None;
            self.status.servo = ServoOutput::Off;
            return ActuatorCommand::Disarmed;
        };
        let est = self.estimate();
        let r_t: M3 = *est.q_tgp.to_rotation_matrix().matrix();
        let r_f: M3 = *est.q_fp.to_rotation_matrix().matrix();
        let thrust_axis = -r_t.column(2).into_owned();
        let ThrustSetpoint {
            q_tgp: q_tgp_sp,
            thrust,
            ..
        } = self.pos_ctrl.update(
            sp,
            &est.position,
            &est.velocity,
            &thrust_axis,
            dt,
            self.thrust_saturated || self.thrust_limit.is_some(),
        );
        let thrust = self.thrust_limit.map_or(thrust, |l| thrust.min(l));
        // Under the thrust limit (on the ground: the spool-up, a touchdown) the thrust part is
        // level, at the heading asked for. The tilt the outer loop wants is the direction of
        // its acceleration vector, whose vertical part a landing's setpoint sinking into the
        // ground shrinks towards nothing: any horizontal demand left (a held integrator's wind
        // correction, a drifting estimate without GNSS) then tilts it towards 90° — measured,
        // the thrust part on its joint stops and the vehicle tipped over at a touchdown.
        let q_tgp_sp = if self.thrust_limit.is_some() {
            UnitQuaternion::from_euler_angles(0.0, 0.0, q_tgp_sp.euler_angles().2)
        } else {
            q_tgp_sp
        };
        // With the fuselage held (level or a posture) the thrust part tilts relative to it only
        // as far as the joint goes: a tilt asked for beyond the travel would put the joint on
        // its stop, where the two bodies' attitude loops fight and the yaw is lost (and the
        // jam detector, comparing with the setpoint, would see a joint that does not follow).
        // The fuselage's setpoint (none in follow): level or the posture, at its own heading.
        let q_fp_target = match self.fuselage {
            FuselageMode::Follow => None,
            FuselageMode::Level => Some((0.0, 0.0)),
            FuselageMode::Hold { roll, pitch } => Some((roll, pitch)),
        }
        .map(|(roll, pitch)| {
            UnitQuaternion::from_euler_angles(roll, pitch, est.q_fp.euler_angles().2)
        });
        let q_tgp_sp = match &q_fp_target {
            None => q_tgp_sp,
            Some(q_fp_sp) => {
                let limits = self.joint_travel.map(|t| (t - JOINT_TILT_MARGIN).max(0.0));
                within_joint_travel(q_fp_sp, &q_tgp_sp, &limits)
            }
        };
        let tgp_sp = AttitudeSetpoint {
            q: q_tgp_sp,
            rate_ff: V3::zeros(),
        };
        let forces = estimate_forces(self.m_f, &self.accel_fp, &r_f, &r_t);

        let (alloc, tau_t_tot, tau_f_tot, q_fp_sp, servo, rates_sp) = match q_fp_target {
            None => {
                let tau = self.tgp_follow_ctrl.update(
                    &tgp_sp,
                    &est.q_tgp,
                    &est.rates_tgp,
                    dt,
                    self.saturated,
                );
                self.servo_goal = None;
                let servo = self.servo_hold_centre(&est);
                let alloc = Allocation {
                    tau_rotors: tau.torque_frd,
                    ..Allocation::default()
                };
                let rates = (tau.rate_sp, V3::zeros());
                (alloc, tau.torque_frd, V3::zeros(), None, servo, rates)
            }
            Some(q_fp_sp) => {
                // Position servo mode on the ground (the spool-up's thrust limit): the servos set
                // the thrust part's tilt (see `servo_output`); the rotors keep the yaw only, and
                // the roll and pitch integrators wait, or the two would fight, the mixer
                // saturate and the yaw be lost.
                let servos_tilt =
                    self.servo_mode == ServoMode::Position && self.thrust_limit.is_some();
                let frozen = if servos_tilt {
                    [true, true, self.saturated[2]]
                } else {
                    self.saturated
                };
                let tau_t = self
                    .tgp_ctrl
                    .update(&tgp_sp, &est.q_tgp, &est.rates_tgp, dt, frozen);
                // Torque servo mode on the ground (the thrust limit): the fuselage stands where
                // the ground puts it. Its loop holds it there — its own attitude as the
                // setpoint, the integrator emptied — instead of levelling it against the
                // ground: the servos' torque that winds up for that pushes the thrust part, on
                // a third of the hover thrust, onto the joint's stops (measured: a touchdown
                // 2° off level, the joint on both stops in 0.4 s, the vehicle tipped over).
                let q_fp_sp = if self.servo_mode == ServoMode::Torque && self.thrust_limit.is_some()
                {
                    self.fp_ctrl.reset();
                    est.q_fp
                } else {
                    q_fp_sp
                };
                let tau_f = self.fp_ctrl.update(
                    &AttitudeSetpoint {
                        q: q_fp_sp,
                        rate_ff: V3::zeros(),
                    },
                    &est.q_fp,
                    &est.rates_fp,
                    dt,
                    [false; 3],
                );
                let mut alloc = allocate(
                    &tau_t.torque_frd,
                    &tau_f.torque_frd,
                    &forces,
                    &r_f,
                    &r_t,
                    self.l_uf,
                    self.l_ut,
                );
                if servos_tilt {
                    alloc.tau_rotors.x = 0.0;
                    alloc.tau_rotors.y = 0.0;
                }
                let servo = self.servo_output(tick.now, &alloc, &est, &q_tgp_sp, &q_fp_sp);
                (
                    alloc,
                    tau_t.torque_frd,
                    tau_f.torque_frd,
                    Some(q_fp_sp),
                    servo,
                    (tau_t.rate_sp, tau_f.rate_sp),
                )
            }
        };
        let tilt_rate = est.rates_tgp.xy().norm();
        if tilt_rate.is_finite() {
            self.tgp_tilt_rate += (tilt_rate - self.tgp_tilt_rate) * (dt / TILT_RATE_TAU).min(1.0);
        }
        let joint_tracking = self.joint_tracking(&est, q_fp_sp.as_ref(), &q_tgp_sp);
        let mix = self.mixer.mix(thrust, &alloc.tau_rotors);
        self.saturated = [mix.saturated[0], mix.saturated[1], mix.saturated[2]];
        self.thrust_saturated = mix.thrust_saturated;
        let span = self.max_thrust - self.min_thrust;
        let motors = mix
            .thrust
            .map(|f| ((f - self.min_thrust) / span).clamp(0.0, 1.0));
        self.status = CoreStatus {
            now: tick.now,
            thrust,
            q_tgp_sp: Some(q_tgp_sp),
            q_fp_sp,
            tau_tgp_total: tau_t_tot,
            tau_fp_total: tau_f_tot,
            rates_tgp_sp: rates_sp.0,
            rates_fp_sp: rates_sp.1,
            forces,
            allocation: alloc,
            mixer: mix,
            servo,
            joint_tracking,
        };
        ActuatorCommand::Armed {
            motors,
            servos: servo,
        }
    }
}

/// Margin a thrust-part attitude setpoint keeps from the joint's hard stops, rad: the same as a
/// fuselage posture's ([`POSTURE_MARGIN`], 2°), so that under a posture at the edge of its range
/// the thrust part can still hover level.
const JOINT_TILT_MARGIN: f64 = POSTURE_MARGIN;

/// `q_tgp` with its thrust axis brought within `limits` (roll, pitch, rad) of the joint, seen
/// from the fuselage attitude `q_fp`: the joint's outer axis pitches on the fuselage, its inner
/// axis rolls the thrust part, so the thrust part's z axis in the fuselage frame is
/// (cos φ sin θ, −sin φ, cos φ cos θ). Heading as `q_tgp` had it (in
/// [`crate::position_control::attitude_from_thrust`]'s sense); unchanged when within.
pub fn within_joint_travel(
    q_fp: &UnitQuaternion<f64>,
    q_tgp: &UnitQuaternion<f64>,
    limits: &Vector2<f64>,
) -> UnitQuaternion<f64> {
    let z = q_fp.inverse() * (q_tgp * V3::z());
    let roll = (-z[1]).clamp(-1.0, 1.0).asin();
    let pitch = z[0].atan2(z[2]);
    let (r, p) = (
        roll.clamp(-limits[0], limits[0]),
        pitch.clamp(-limits[1], limits[1]),
    );
    if (r, p) == (roll, pitch) {
        return *q_tgp;
    }
    let z_rel = V3::new(r.cos() * p.sin(), -r.sin(), r.cos() * p.cos());
    let z_b = q_fp * z_rel;
    // The heading as the position controller gave it: its body y axis lies across it.
    let y_b = q_tgp * V3::y();
    crate::position_control::attitude_from_thrust(&z_b, (-y_b[0]).atan2(y_b[1]))
}

#[cfg(test)]
mod joint_travel_tests {
    use super::{V3, within_joint_travel};
    use nalgebra::{UnitQuaternion, Vector2};

    fn joint_angles(q_fp: &UnitQuaternion<f64>, q_tgp: &UnitQuaternion<f64>) -> (f64, f64) {
        let z = q_fp.inverse() * (q_tgp * V3::z());
        ((-z[1]).asin(), z[0].atan2(z[2]))
    }

    #[test]
    fn a_tilt_beyond_the_travel_is_brought_to_it_and_one_within_is_kept() {
        let lim = Vector2::new(27f64.to_radians(), 27f64.to_radians());
        let level = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0);
        // Within: unchanged, bit for bit.
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        assert_eq!(within_joint_travel(&level, &q, &lim), q);
        // 40° of roll, 10° of pitch at a heading of 1 rad (as the position controller makes
        // it): roll brought to 27°, pitch kept.
        let tilted = UnitQuaternion::from_euler_angles(40f64.to_radians(), 10f64.to_radians(), 1.0);
        let q = crate::position_control::attitude_from_thrust(&(tilted * V3::z()), 1.0);
        let (r0, p0) = joint_angles(&level, &q);
        let out = within_joint_travel(&level, &q, &lim);
        let (r, p) = joint_angles(&level, &out);
        assert!(
            (r - 27f64.to_radians()).abs() < 1e-9,
            "roll {}",
            r.to_degrees()
        );
        assert!(
            (p - p0).abs() < 1e-9,
            "pitch {} was {}",
            p.to_degrees(),
            p0.to_degrees()
        );
        assert!(r0 > r);
        // The heading as the position controller defines it: the body y axis across it.
        let x_c = V3::new(1f64.cos(), 1f64.sin(), 0.0);
        assert!(
            (out * V3::y()).dot(&x_c).abs() < 1e-9,
            "the heading is kept"
        );
        // Seen from a tilted fuselage (a held posture of 20° pitch), the limit is relative.
        let fp = UnitQuaternion::from_euler_angles(0.0, 20f64.to_radians(), 0.0);
        let q = UnitQuaternion::from_euler_angles(0.0, -20f64.to_radians(), 0.0);
        let (_, p) = joint_angles(&fp, &within_joint_travel(&fp, &q, &lim));
        assert!(
            (p + 27f64.to_radians()).abs() < 1e-9,
            "pitch {}",
            p.to_degrees()
        );
    }
}
