//! The failsafe monitor: sans-IO detectors for every fault the vehicle can meet in flight, and
//! the action each asks for, escalating as PX4 does (warn → hold → return → land → disarm).
//!
//! Each tick the flight loop gives the monitor an [`Observation`] (the tick's samples, the
//! estimate, the commander's state, the core's outputs); the monitor keeps the faults that are
//! active as a [`FaultSet`] and returns a [`Decision`]: the most severe action among them, and
//! whether it is new. An action never steps down by itself during a flight: once returning, the
//! vehicle returns even if the link comes back (the pilot can take over by changing mode; a
//! fault then acts again only if it asks for more). Everything resets at disarm.
//!
//! The degradations that keep the vehicle flyable (the other IMU through the joint angles, the
//! servos locked in `follow`) are the flight core's; the monitor says which are needed
//! ([`FaultSet::contains`] of [`Fault::ImuTgp`], [`Fault::ImuFp`], [`Fault::Servo`]).

use t3_hal::types::{FixType, ImuSample, Tick};

mod battery;
mod faults;
mod settings;

pub use battery::BatteryModel;
pub use faults::{Action, FAULTS, Fault, FaultSet};
pub use settings::FailsafeParams;

/// What the monitor sees in one tick.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Time, s.
    pub now: f64,
    /// Armed.
    pub armed: bool,
    /// Armed and off the ground.
    pub flying: bool,
    /// The tick's samples.
    pub tick: &'a Tick,
    /// Ground station heard (`None`: never heard).
    pub gcs_connected: Option<bool>,
    /// The commander left Offboard for lack of setpoints (this tick or earlier in the flight).
    pub offboard_lost: bool,
    /// The commander left a stick mode for lack of input.
    pub manual_lost: bool,
    /// Outside the geofence.
    pub fence_breached: bool,
    /// Estimated roll and pitch of the thrust part, rad.
    pub tgp_roll_pitch: [f64; 2],
    /// What the fuselage is asked to do.
    pub fuselage: t3_core::FuselageMode,
    /// The joint against its command, and whether its servos push (the flight core's).
    pub joint_tracking: t3_core::JointTracking,
    /// The mixer could not give the collective or the roll and pitch torques in full.
    pub saturated: bool,
    /// The estimator's counters.
    pub ekf: t3_core::ekf::EkfStatus,
    /// Battery voltage (NaN unknown), V, and current (NaN unknown), A.
    pub battery: (f64, f64),
}

/// The monitor's answer for one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Decision {
    /// The faults active now.
    pub active: FaultSet,
    /// The action in force (the most severe taken this flight).
    pub action: Action,
    /// A fault that asks for more than was in force: it and its action (act on it now).
    pub new: Option<(Fault, Action)>,
}

/// How an IMU looks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct ImuCheck {
    last: Option<f64>,
    prev: Option<(nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)>,
    same: u32,
    wild: u32,
    seen: bool,
}

/// Samples in a row that make a fault (stuck, implausible): 50 ms at 500 Hz.
const IMU_BAD_SAMPLES: u32 = 25;

impl ImuCheck {
    /// Is the IMU failed after this tick's sample (`None`: none came)?
    fn update(&mut self, now: f64, s: Option<&ImuSample>, stale_after: f64) -> bool {
        if let Some(s) = s {
            self.seen = true;
            self.last = Some(now);
            // The same rule the core drops samples by.
            if !t3_core::flight_core::imu_plausible(s) {
                self.wild = self.wild.saturating_add(1);
            } else {
                self.wild = 0;
            }
            // Real sensors are noisy: readings equal to the last bit for bit, sample after
            // sample, are a frozen sensor.
            if self.prev == Some((s.gyro_frd, s.accel_frd)) {
                self.same = self.same.saturating_add(1);
            } else {
                self.same = 0;
            }
            self.prev = Some((s.gyro_frd, s.accel_frd));
        }
        let stale = self.seen && self.last.is_some_and(|t| now - t > stale_after);
        stale || self.wild >= IMU_BAD_SAMPLES || self.same >= IMU_BAD_SAMPLES
    }
}

/// How long the evidence of a jam must hold to be one, s (aggressive flying: at most 0.5 s).
pub const JAM_TIME: f64 = 1.0;

/// A thrust part tilting slower than this on average (over 0.2 s) while far from its setpoint
/// is stuck, rad/s (about 57°/s; aggressive flying that leaves it behind its setpoint turns it
/// several times faster).
pub const JAM_RATE: f64 = 1.0;

/// The monitor.
#[derive(Debug, Clone, PartialEq)]
pub struct Monitor {
    params: FailsafeParams,
    battery_model: BatteryModel,
    active: FaultSet,
    /// Faults latched for the flight (a failed IMU or servo stays failed until disarm).
    latched: FaultSet,
    taken: Action,
    imu: [ImuCheck; 2],
    last_fix: Option<f64>,
    degraded_since: Option<f64>,
    saturated_since: Option<f64>,
    servo_last: Option<f64>,
    servo_seen: bool,
    /// Since when the joint has been away from its command while the servos push.
    jammed_since: Option<f64>,
    /// When the mixer last saturated.
    saturated_at: Option<f64>,
    /// The fuselage mode and since when it has been asked for.
    fuselage_since: Option<(t3_core::FuselageMode, f64)>,
    /// Charge drawn since the start, mAh, and the charge at the start (fraction).
    drawn_mah: f64,
    initial: Option<f64>,
    remaining: f64,
    last_now: Option<f64>,
    resets_at_arm: u32,
    /// Since when every GNSS fix has failed the estimator's horizontal test.
    gnss_refused_since: Option<f64>,
    /// The last RC frame without the receiver's failsafe flag (`None`: no receiver seen yet).
    rc_last: Option<f64>,
    /// The RC receiver is lost (silent, or in its own failsafe) — not just the MAVLink sticks.
    rc_receiver_lost: bool,
}

impl Monitor {
    /// A monitor for a vehicle with `battery`.
    pub fn new(params: FailsafeParams, battery: BatteryModel) -> Self {
        Self {
            params,
            battery_model: battery,
            active: FaultSet::default(),
            latched: FaultSet::default(),
            taken: Action::None,
            imu: [ImuCheck::default(); 2],
            last_fix: None,
            degraded_since: None,
            saturated_since: None,
            servo_last: None,
            servo_seen: false,
            jammed_since: None,
            saturated_at: None,
            fuselage_since: None,
            drawn_mah: 0.0,
            initial: None,
            remaining: f64::NAN,
            last_now: None,
            resets_at_arm: 0,
            gnss_refused_since: None,
            rc_last: None,
            rc_receiver_lost: false,
        }
    }

    /// The parameters, to change.
    pub fn params_mut(&mut self) -> &mut FailsafeParams {
        &mut self.params
    }

    /// The parameters.
    pub fn params(&self) -> &FailsafeParams {
        &self.params
    }

    /// The faults active after the last tick.
    pub fn active(&self) -> FaultSet {
        self.active
    }

    /// The action in force.
    pub fn action(&self) -> Action {
        self.taken
    }

    /// Estimated remaining battery charge, fraction (NaN until a battery sample).
    pub fn battery_remaining(&self) -> f64 {
        self.remaining
    }

    /// Charge drawn since the start, mAh (NaN until a battery sample).
    pub fn battery_drawn_mah(&self) -> f64 {
        if self.remaining.is_finite() {
            self.drawn_mah
        } else {
            f64::NAN
        }
    }

    /// One tick.
    pub fn update(&mut self, o: &Observation<'_>) -> Decision {
        let p = self.params;
        let dt = self.last_now.map_or(0.0, |l| (o.now - l).clamp(0.0, 0.1));
        self.last_now = Some(o.now);
        if !o.armed {
            // Disarmed: everything starts afresh at the next arming (the pre-arm checks see the
            // faults that are still there).
            self.taken = Action::None;
            self.latched = FaultSet::default();
            self.resets_at_arm = o.ekf.divergence_resets;
            self.saturated_since = None;
            self.jammed_since = None;
        }
        let mut f = FaultSet::default();
        let t = o.tick;

        f.set(Fault::GcsLink, o.gcs_connected == Some(false));
        f.set(Fault::Offboard, o.offboard_lost);
        // RC: a receiver that has spoken goes silent for COM_RC_LOSS_T, or reports its own
        // failsafe (CRSF link quality 0, SBUS failsafe bit); or the MAVLink sticks stop.
        if t.rc.is_some_and(|r| !r.failsafe) {
            self.rc_last = Some(o.now);
        }
        self.rc_receiver_lost = t.rc.is_some_and(|r| r.failsafe)
            || self
                .rc_last
                .is_some_and(|last| o.now - last > p.rc_loss_timeout);
        f.set(Fault::Rc, o.manual_lost || self.rc_receiver_lost);
        f.set(Fault::Geofence, o.fence_breached);

        // Battery.
        let (v, i) = o.battery;
        if v.is_finite() && v > 0.0 {
            let by_v = self.battery_model.by_voltage(v, i);
            let start = *self.initial.get_or_insert(by_v);
            if i.is_finite() {
                self.drawn_mah += i.max(0.0) * dt / 3.6;
            }
            let by_charge = start - self.drawn_mah / self.battery_model.capacity_mah.max(1.0);
            // The voltage is noisy: filter it (τ ≈ 2 s).
            let by_v = if self.remaining.is_finite() {
                self.remaining + (by_v - self.remaining) * (dt / 2.0).min(1.0)
            } else {
                by_v
            };
            self.remaining = by_v.min(by_charge).clamp(0.0, 1.0);
        }
        let r = self.remaining;
        let [low, crit, emerg] = p.battery_thresholds;
        f.set(Fault::BatteryLow, r.is_finite() && r < low);
        f.set(Fault::BatteryCritical, r.is_finite() && r < crit);
        f.set(Fault::BatteryEmergency, r.is_finite() && r < emerg);

        // GNSS.
        if let Some(g) = t.gnss
            && !matches!(g.fix, FixType::None)
        {
            self.last_fix = Some(o.now);
            let bad = !g.h_acc.is_finite() || g.h_acc > p.gnss_eph;
            if bad {
                self.degraded_since.get_or_insert(o.now);
            } else {
                self.degraded_since = None;
            }
        }
        let lost = self.last_fix.is_some_and(|l| o.now - l > p.gnss_delay);
        f.set(Fault::GnssLost, lost);
        f.set(
            Fault::GnssDegraded,
            !lost
                && self
                    .degraded_since
                    .is_some_and(|s| o.now - s >= p.gnss_delay),
        );

        // IMUs: a failure stays for the flight (an IMU that failed once is not trusted again).
        let bad_tgp = self.imu[0].update(o.now, t.imu_tgp.as_ref(), p.imu_stale);
        let bad_fp = self.imu[1].update(o.now, t.imu_fp.as_ref(), p.imu_stale);
        // Both at once cannot be flown: the estimator is then what fails. On the ground they
        // are reported as they are (the pre-arm checks), in flight latched.
        f.set(Fault::ImuTgp, bad_tgp && !bad_fp);
        f.set(Fault::ImuFp, bad_fp && !bad_tgp);
        self.latch(Fault::ImuTgp, o.armed && bad_tgp && !bad_fp);
        self.latch(Fault::ImuFp, o.armed && bad_fp && !bad_tgp);

        // Servos: feedback, and the fuselage held level while it is asked to be.
        if t.servo.is_some() {
            self.servo_seen = true;
            self.servo_last = Some(o.now);
        }
        let no_feedback = self.servo_seen && self.servo_last.is_some_and(|l| o.now - l > 0.2);
        // A jammed joint, from what a jam is rather than from attitude error alone: the joint
        // stays more than T3_FD_JAM_ANG from where its servos are commanded to put it, or the
        // thrust part stays more than twice that from its setpoint without turning (slower
        // than JAM_RATE: it drags a fuselage it cannot move against; not while the mixer
        // has saturated within JAM_TIME, which explains it), for JAM_TIME.
        // Aggressive flying leaves the thrust part behind its setpoint too, but turning fast
        // (`tests/jam_detector.rs` measures both). Judged once the fuselage's mode has stood
        // for a second (a new posture takes a moment).
        if o.saturated {
            self.saturated_at = Some(o.now);
        }
        let saturated_lately = self.saturated_at.is_some_and(|t| o.now - t < JAM_TIME);
        let steady_for = match self.fuselage_since {
            Some((mode, since)) if mode == o.fuselage => o.now - since,
            _ => {
                self.fuselage_since = Some((o.fuselage, o.now));
                0.0
            }
        };
        let limit = p.jam_angle_deg.to_radians();
        let jt = &o.joint_tracking;
        let jammed = o.flying
            && steady_for > 1.0
            && (jt.error.iter().any(|e| e.abs() > limit)
                || (jt.tgp_error > 2.0 * limit && jt.tgp_rate < JAM_RATE && !saturated_lately));
        let jammed_long = if jammed {
            o.now - *self.jammed_since.get_or_insert(o.now) > JAM_TIME
        } else {
            self.jammed_since = None;
            false
        };
        f.set(Fault::Servo, no_feedback);
        self.latch(Fault::Servo, o.armed && (no_feedback || jammed_long));

        // Motors.
        let saturated = o.flying && o.saturated;
        let saturated_long = if saturated {
            o.now - *self.saturated_since.get_or_insert(o.now) > p.saturation_time
        } else {
            self.saturated_since = None;
            false
        };
        f.set(Fault::MotorSaturation, saturated_long);
        let [lr, lp] = p.attitude_limit_deg.map(f64::to_radians);
        self.latch(
            Fault::MotorFailure,
            o.flying && (o.tgp_roll_pitch[0].abs() > lr || o.tgp_roll_pitch[1].abs() > lp),
        );

        // Estimator: a divergence reset in flight (a group of GNSS measurements refused by the
        // gate for a second while fixes kept coming), or the horizontal position or velocity
        // test ratio above 1 on every fix for 2 s. A reset after an outage is not a divergence.
        if t.gnss.is_some() {
            let refused = o.ekf.pos_test_ratio > 1.0 || o.ekf.vel_test_ratio > 1.0;
            if !refused {
                self.gnss_refused_since = None;
            } else if self.gnss_refused_since.is_none() {
                self.gnss_refused_since = Some(o.now);
            }
        }
        let refusing = self.gnss_refused_since.is_some_and(|s| o.now - s > 2.0);
        self.latch(
            Fault::Estimator,
            o.flying && (o.ekf.divergence_resets > self.resets_at_arm || refusing) && !lost,
        );

        let active = FaultSet(f.0 | self.latched.0);
        self.active = active;
        // The action each asks for; the worst of them.
        let mut worst: Option<(Fault, Action)> = None;
        for fault in active.iter() {
            let a = self.action_for(fault);
            if worst.is_none_or(|(_, w)| a > w) {
                worst = Some((fault, a));
            }
        }
        let mut new = None;
        if let Some((fault, a)) = worst
            && a > self.taken
            && o.armed
        {
            self.taken = a;
            new = Some((fault, a));
        }
        Decision {
            active,
            action: self.taken,
            new,
        }
    }

    fn latch(&mut self, f: Fault, now_bad: bool) {
        if now_bad {
            self.latched.set(f, true);
        }
    }

    /// The action `fault` asks for under the parameters.
    pub fn action_for(&self, fault: Fault) -> Action {
        let p = &self.params;
        match fault {
            Fault::GcsLink => p.link_action,
            // A lost RC receiver takes NAV_RCL_ACT (at least a warning).
            Fault::Rc if self.rc_receiver_lost => p.rc_action.max(Action::Warn),
            // The commander already acts (and says so) when these happen: the monitor records
            // them.
            Fault::Offboard | Fault::Geofence | Fault::Rc => Action::Warn,
            Fault::BatteryLow => Action::Warn,
            Fault::BatteryCritical => match p.battery_action {
                2 => Action::Land,
                3 => Action::Return,
                _ => Action::Warn,
            },
            Fault::BatteryEmergency => match p.battery_action {
                2 | 3 => Action::Land,
                _ => Action::Warn,
            },
            // Without a position the vehicle cannot hold or return: it lands on the estimate's
            // dead reckoning (baro height, the last velocity).
            Fault::GnssLost | Fault::GnssDegraded | Fault::Estimator => Action::Land,
            Fault::ImuTgp | Fault::ImuFp | Fault::Servo | Fault::MotorSaturation => Action::Land,
            Fault::MotorFailure => Action::Disarm,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn obs(now: f64, tick: &Tick) -> Observation<'_> {
        Observation {
            now,
            armed: true,
            flying: true,
            tick,
            gcs_connected: Some(true),
            offboard_lost: false,
            manual_lost: false,
            fence_breached: false,
            tgp_roll_pitch: [0.0; 2],
            fuselage: t3_core::FuselageMode::Level,
            joint_tracking: Default::default(),
            saturated: false,
            ekf: Default::default(),
            battery: (16.4, 10.0),
        }
    }

    fn model() -> BatteryModel {
        BatteryModel::of(&t3_config::Vehicle::default())
    }

    #[test]
    fn every_fault_has_a_text_for_every_action() {
        for f in FAULTS {
            assert_eq!(FAULTS[f as usize], f);
            assert!(f.text(Action::Land).ends_with(": landing"));
            assert!(f.text(Action::None).starts_with("Failsafe: "));
        }
    }

    #[test]
    fn battery_escalates_warn_return_land_and_never_steps_down() {
        let mut m = Monitor::new(FailsafeParams::default(), model());
        let tick = Tick::default();
        let cells = 4.0;
        let mut seen = Vec::new();
        // The voltage falls from 40 % to 2 % at no load; the action escalates once per step.
        for k in 0..4000 {
            let rem = 0.40 - 0.38 * f64::from(k) / 4000.0;
            let v = cells * (3.3 + 0.9 * rem);
            let mut o = obs(f64::from(k) * 0.01, &tick);
            o.battery = (v, f64::NAN);
            let d = m.update(&o);
            if let Some(n) = d.new {
                seen.push((n, (rem * 100.0).round()));
            }
        }
        let actions: Vec<_> = seen.iter().map(|((f, a), _)| (*f, *a)).collect();
        assert_eq!(
            actions,
            vec![
                (Fault::BatteryLow, Action::Warn),
                (Fault::BatteryCritical, Action::Return),
                (Fault::BatteryEmergency, Action::Land),
            ],
            "{seen:?}"
        );
        // Each at its threshold, within the lag of the voltage filter (2 s × 0.95 %/s).
        for (((_, _), at), thr) in seen.iter().zip([15.0, 7.0, 5.0]) {
            assert!(*at <= thr && *at >= thr - 3.0, "{seen:?}");
        }
        // A voltage that recovers (load gone) does not step the action down.
        let mut o = obs(50.0, &tick);
        o.battery = (16.8, f64::NAN);
        assert_eq!(m.update(&o).action, Action::Land);
    }

    #[test]
    fn the_charge_drawn_counts_when_the_voltage_looks_fine() {
        let mut m = Monitor::new(FailsafeParams::default(), model());
        let tick = Tick::default();
        // 5000 mAh at 100 A: 85 % drawn (15 % left) in 153 s while the voltage reads full.
        let mut first = None;
        for k in 0..4000 {
            let mut o = obs(f64::from(k) * 0.05, &tick);
            o.battery = (16.8 - 100.0 * 0.025, 100.0);
            let d = m.update(&o);
            if d.active.contains(Fault::BatteryLow) && first.is_none() {
                first = Some(o.now);
            }
        }
        let at = first.unwrap();
        assert!((at - 153.0).abs() < 0.1, "low at {at} s");
    }

    #[test]
    fn a_frozen_imu_and_a_silent_one_are_failed_a_noisy_one_is_not() {
        let mut m = Monitor::new(FailsafeParams::default(), model());
        let sample = |k: u32, noisy: bool| ImuSample {
            t: t3_hal::types::Timestamp::from_micros(u64::from(k) * 2000),
            gyro_frd: nalgebra::Vector3::new(
                if noisy { f64::from(k % 7) * 1e-4 } else { 0.0 },
                0.0,
                0.0,
            ),
            accel_frd: nalgebra::Vector3::new(0.0, 0.0, -9.81),
            count: 2,
        };
        for k in 0..100 {
            let tick = Tick {
                imu_tgp: Some(sample(k, true)),
                imu_fp: Some(sample(k, true)),
                ..Tick::default()
            };
            let d = m.update(&obs(f64::from(k) * 0.002, &tick));
            assert!(d.active.is_empty(), "{:?}", d.active);
        }
        // The FP unit freezes: failed after 25 samples, and the TGP is not.
        let mut failed_at = None;
        for k in 100..200 {
            let tick = Tick {
                imu_tgp: Some(sample(k, true)),
                imu_fp: Some(sample(100, false)),
                ..Tick::default()
            };
            let d = m.update(&obs(f64::from(k) * 0.002, &tick));
            if d.active.contains(Fault::ImuFp) && failed_at.is_none() {
                failed_at = Some(k);
                assert_eq!(d.new, Some((Fault::ImuFp, Action::Land)));
            }
            assert!(!d.active.contains(Fault::ImuTgp));
        }
        assert_eq!(failed_at, Some(100 + IMU_BAD_SAMPLES));
        // Silent TGP on a fresh monitor: failed once 30 ms pass.
        let mut m = Monitor::new(FailsafeParams::default(), model());
        let tick = Tick {
            imu_tgp: Some(sample(0, true)),
            imu_fp: Some(sample(0, true)),
            ..Tick::default()
        };
        m.update(&obs(0.0, &tick));
        let only_fp = |k: u32| Tick {
            imu_fp: Some(sample(k, true)),
            ..Tick::default()
        };
        assert!(
            !m.update(&obs(0.028, &only_fp(14)))
                .active
                .contains(Fault::ImuTgp)
        );
        assert!(
            m.update(&obs(0.032, &only_fp(16)))
                .active
                .contains(Fault::ImuTgp)
        );
    }

    #[test]
    fn link_loss_acts_as_configured_and_a_disarm_resets() {
        let mut m = Monitor::new(FailsafeParams::default(), model());
        let tick = Tick::default();
        let mut o = obs(0.0, &tick);
        o.gcs_connected = Some(false);
        // PX4's default: disabled.
        let d = m.update(&o);
        assert!(d.active.contains(Fault::GcsLink));
        assert_eq!(
            d.new,
            Some((Fault::GcsLink, Action::None)).filter(|_| false)
        );
        m.params_mut().link_action = Action::from_px4_link(2);
        o.now = 1.0;
        assert_eq!(m.update(&o).new, Some((Fault::GcsLink, Action::Return)));
        o.now = 2.0;
        assert_eq!(m.update(&o).new, None, "once");
        o.armed = false;
        o.flying = false;
        o.now = 3.0;
        assert_eq!(m.update(&o).action, Action::None);
    }
}
