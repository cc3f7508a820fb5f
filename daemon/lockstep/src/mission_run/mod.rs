//! `t3d mission run`: a plan flown headless by the daemon's own flight software ([`FlightLoop`],
//! the code the flight thread runs) on the simulator in lockstep, from the plan's planned home:
//! load, arm, Mission, to the end of the mission, land, disarm; then the pass criteria, graded on
//! the simulator's truth.

use std::sync::Arc;

use nalgebra::Vector3;
use t3_hal::Hal;
use t3_hal::geo::{GeoPoint, LocalFrame};
use t3_hal::sim::{Pacing, SimHal, SimHalConfig};
use t3_mission::{Fence, MissionItem, Plan, cmd, frame};

use crate::edges::Lockstep;
use crate::scenario::scenario_vehicle;
use t3_core::FuselageMode;
use t3_vehicle::commander::{FlightMode, Outcome, Request};
use t3_vehicle::flight_loop::FlightLoop;

mod options;
mod result;
mod track;

pub use options::{FAULT_KINDS, FaultSpec, InjectedFault, RunOptions, VehicleDispersion};
pub use result::{RunError, RunResult, RunSample, WaypointResult};
use track::{planned_track, tilt_deg, to_segment};

type V3 = Vector3<f64>;

/// Flies `plan` and judges it.
pub fn run(plan: &Plan, opts: &RunOptions) -> Result<RunResult, RunError> {
    if plan.mission.is_empty() {
        return Err(RunError::Empty);
    }
    let home = plan.home.unwrap_or(GeoPoint {
        lat_deg: 47.397742,
        lon_deg: 8.545594,
        alt_m: 488.0,
    });
    let frame_home = LocalFrame::new(home);
    let mut reasons = Vec::new();
    // The fence, for grading the flown track (the commander checks the mission against it
    // before arming and acts on a breach in flight).
    let fence = Fence::from_items(&plan.fence, &frame_home);
    let return_alt = 10.0;
    let planned = planned_track(&plan.mission, &home, return_alt, &plan.rally);
    opts.check_dispersion().map_err(RunError::Dispersion)?;
    // The flight software flies the vehicle's description; the simulator flies it as dispersed.
    let vehicle = scenario_vehicle(&t3_config::Vehicle::default(), opts.gnss);
    let sim_vehicle = opts.dispersion.apply(&vehicle);
    let mut world = t3_sim::world::WorldParams {
        seed: opts.seed,
        fp_com_offset: t3_sim::math::Vec3::from(opts.dispersion.fp_cg_offset_m),
        ..Default::default()
    };
    world.dt = 1.0 / opts.physics_hz;
    if let Some((speed, from_deg)) = opts.wind {
        // Blowing from `from_deg`: the air moves the other way.
        let d = from_deg.to_radians();
        world.wind.steady_ned = t3_sim::math::Vec3::new(-speed * d.cos(), -speed * d.sin(), 0.0);
    }
    world.wind.gust_std = opts.gust_m_s;
    let mut hal = SimHal::new(
        &sim_vehicle,
        SimHalConfig {
            pacing: match opts.speed {
                Some(speed) => Pacing::RealTime { speed },
                None => Pacing::AsFastAsPossible,
            },
            home,
            world,
            // An RC receiver is bound when its loss is to be injected.
            rc_receiver: opts
                .faults
                .iter()
                .any(|f| matches!(f.fault, InjectedFault::Sim(t3_hal::sim::SimFault::RcLoss))),
            ..SimHalConfig::default()
        },
    )?;
    if let Some(b) = opts.battery_remaining {
        hal.world_mut().battery_mut().set_remaining(b);
    }
    let mut fl = FlightLoop::new(&vehicle);
    fl.set_utc_at_zero(opts.utc_start);
    let logger = match &opts.log_dir {
        Some(dir) => Some(t3_log::flight_log::start(
            t3_log::flight_log::LogConfig {
                dir: dir.clone(),
                // From the first tick: a replay needs the core's whole history.
                mode: t3_log::flight_log::LogMode::Always,
                max_bytes: u64::MAX,
            },
            Vec::new(),
            &vehicle,
        )?),
        None => None,
    };
    if opts.fuselage != FuselageMode::Level {
        fl.request(Request::Fuselage(opts.fuselage));
    }
    for (name, value) in &opts.params {
        let index = t3_vehicle::params::index_of(name)
            .ok_or_else(|| RunError::Param(name.clone(), "no such parameter".into()))?;
        let def = &t3_vehicle::params::PARAMS[index];
        if !(value.is_finite() && (def.min..=def.max).contains(value)) {
            return Err(RunError::Param(
                name.clone(),
                format!("{value} is outside {}..={}", def.min, def.max),
            ));
        }
        fl.request(Request::Param {
            index,
            value: *value,
        });
    }
    let mut pending_faults = opts.faults.clone();
    pending_faults.sort_by(|a, b| a.at.total_cmp(&b.at));
    let injecting = !opts.faults.is_empty();
    if opts
        .faults
        .iter()
        .any(|f| f.fault == InjectedFault::GcsLoss)
    {
        // A ground station is there until the fault silences it.
        fl.request(Request::GroundStation { connected: true });
    }
    let mut failsafes = Vec::new();
    let mut faults_seen = t3_vehicle::failsafe::FaultSet::default();
    let mut events = Vec::new();
    let length: f64 = planned.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let holds: f64 = plan
        .mission
        .iter()
        .filter(|i| {
            matches!(
                i.command,
                cmd::NAV_LOITER_TIME | cmd::NAV_DELAY | cmd::CONDITION_DELAY
            ) || i.command == cmd::NAV_WAYPOINT
        })
        .map(|i| {
            let p = i.params.map(f64::from);
            if i.command == cmd::NAV_DELAY && p[0] < 0.0 {
                // Until a time of day: at most this long after the start (unless reached late).
                t3_mission::executor::seconds_until(opts.utc_start, p[1], p[2], p[3])
            } else {
                p[0].max(0.0)
            }
        })
        .filter(|v| v.is_finite())
        .sum();
    let timeout = opts.timeout_s.unwrap_or(60.0 + length / 1.0 + holds * 4.0);
    let nav: Vec<(u16, &MissionItem)> = plan
        .mission
        .iter()
        .enumerate()
        .filter(|(_, i)| i.command == cmd::NAV_WAYPOINT && frame::is_global(i.frame))
        .map(|(k, i)| (k as u16, i))
        .collect();
    let wp_pos: Vec<V3> = nav
        .iter()
        .map(|(_, it)| {
            let n = frame_home.to_ned(&GeoPoint {
                lat_deg: it.lat(),
                lon_deg: it.lon(),
                alt_m: if frame::is_relative(it.frame) {
                    home.alt_m + f64::from(it.z)
                } else {
                    f64::from(it.z)
                },
            });
            V3::new(n[0], n[1], n[2])
        })
        .collect();
    let mut closest = vec![f64::INFINITY; nav.len()];
    let mut reached_at: Vec<Option<f64>> = vec![None; nav.len()];
    let mut seen_reached = 0u64;
    let (mut loaded, mut armed_once, mut completed, mut land_sent) = (false, false, false, false);
    let (mut max_fp, mut max_tgp, mut max_track) = (0.0f64, 0.0f64, 0.0f64);
    // The fuselage's tilt while it is asked to be level (a posture item asks otherwise).
    let mut max_fp_level = 0.0f64;
    // Since when the fuselage has been asked to be level (a posture takes a moment to undo).
    let mut level_since: Option<f64> = Some(0.0);
    let mut energy_j = 0.0;
    let mut track = Vec::new();
    let mut samples = Vec::new();
    let mut failsafe: Option<&'static str> = None;
    let mut last_event = 0u32;
    let mut t = 0.0;
    let mut diverged = None;
    let mut next_sample = 0.0;
    // Requests decided after a tick, handed over in the next one's.
    let mut outbox: Vec<Request> = Vec::new();
    loop {
        let tick = match hal.wait_tick() {
            Ok(tick) => tick,
            Err(t3_hal::HalError::Sim(e)) => {
                diverged = Some(e.to_string());
                break;
            }
            Err(e) => return Err(e.into()),
        };
        let dt = tick.now.as_secs_f64() - t;
        t = tick.now.as_secs_f64();
        let snap_before = fl.commander().armed();
        let mut not_flown = false;
        let script = |fl: &mut FlightLoop, hal: &mut SimHal| {
            while pending_faults.first().is_some_and(|f| f.at <= t) {
                let f = pending_faults.remove(0);
                match f.fault {
                    InjectedFault::Sim(x) => hal.inject(x),
                    InjectedFault::Battery(x) => hal.world_mut().battery_mut().set_remaining(x),
                    InjectedFault::GcsLoss => {
                        fl.request(Request::GroundStation { connected: false });
                    }
                }
            }
            for r in outbox.drain(..) {
                fl.request(r);
            }
            if !loaded && fl.core().estimate().healthy && fl.core().origin().is_some() {
                let items: Arc<[MissionItem]> = Arc::from(plan.mission.clone());
                fl.request(Request::Mission(items));
                fl.request(Request::Fence(Arc::from(plan.fence.clone())));
                fl.request(Request::Rally(Arc::from(plan.rally.clone())));
                let set = fl.request(Request::SetMode(FlightMode::Mission));
                let armed = fl.request(Request::Arm { force: false });
                let refused: Vec<String> = [set, armed]
                    .into_iter()
                    .filter_map(|o| match o {
                        Outcome::Denied(why) | Outcome::Unsupported(why) => Some(why),
                        Outcome::Accepted => None,
                    })
                    .collect();
                if refused.is_empty() {
                    loaded = true;
                } else {
                    reasons.push(format!("not flown: {}", refused.join("; ")));
                    not_flown = true;
                }
            }
        };
        let cmd = fl.step(
            &tick,
            &mut Lockstep {
                hal: &mut hal,
                script,
                log: logger.as_ref().map(|(l, _)| l),
            },
        )?;
        if not_flown {
            break;
        }
        let d = fl.failsafe();
        faults_seen.0 |= d.active.0;
        if let Some((f, a)) = d.new {
            failsafes.push((t, f, a));
        }
        let c = fl.commander();
        armed_once |= c.armed();
        let status = c.mission_status();
        if status.state == t3_vehicle::commander::MissionState::Complete {
            completed = true;
        }
        // Items reached since the last look.
        if status.reached_count != seen_reached {
            let new = status.reached_count.saturating_sub(seen_reached).min(16) as usize;
            for &seq in &status.reached[16 - new..] {
                if let Some(k) = nav.iter().position(|(s, _)| *s == seq)
                    && reached_at[k].is_none()
                {
                    reached_at[k] = Some(t);
                }
            }
            seen_reached = status.reached_count;
        }
        let recent = c.events();
        if recent.count() != last_event {
            for ev in recent.since(last_event) {
                failsafe = Some(ev);
                events.push((t, ev));
            }
            last_event = recent.count();
        }
        // A mission that ends in the air: land (what a script does next).
        if completed && c.armed() && !land_sent && c.mode() != FlightMode::Land && !c.landed() {
            let items_end_on_ground = plan
                .mission
                .last()
                .is_some_and(|i| matches!(i.command, cmd::NAV_LAND | cmd::NAV_RETURN_TO_LAUNCH));
            if !items_end_on_ground {
                outbox.push(Request::Land);
                land_sent = true;
            }
        }
        let truth = hal.world().truth();
        let flying = fl.commander().armed() && !fl.commander().landed();
        if flying {
            max_fp = max_fp.max(tilt_deg(&truth.fp.rotation));
            if fl.core().fuselage_mode() == FuselageMode::Level {
                let since = *level_since.get_or_insert(t);
                if t - since > 2.0 {
                    max_fp_level = max_fp_level.max(tilt_deg(&truth.fp.rotation));
                }
            } else {
                level_since = None;
            }
            max_tgp = max_tgp.max(tilt_deg(&truth.tgp.rotation));
        }
        energy_j += truth.battery.voltage * truth.battery.current * dt.max(0.0);
        let p = truth.fp.position_ned;
        let p = V3::new(p[0], p[1], p[2]);
        for (k, w) in wp_pos.iter().enumerate() {
            closest[k] = closest[k].min((p - w).norm());
        }
        if t >= next_sample {
            next_sample = t + 0.1;
            track.push((t, p));
            let servos = match cmd {
                t3_hal::types::ActuatorCommand::Armed { servos, .. } => match servos {
                    t3_hal::types::ServoOutput::Torque(v)
                    | t3_hal::types::ServoOutput::Angle(v) => v,
                    t3_hal::types::ServoOutput::Off => [0.0; 2],
                },
                t3_hal::types::ActuatorCommand::Disarmed => [0.0; 2],
            };
            samples.push(RunSample {
                t,
                position: p,
                fp: [truth.fp.euler[0], truth.fp.euler[1]],
                yaw: truth.fp.euler[2],
                tgp: [truth.tgp.euler[0], truth.tgp.euler[1]],
                motors: cmd.motors(),
                servos,
            });
            if flying && p[2] < -1.0 && planned.len() > 1 {
                let d = planned
                    .windows(2)
                    .map(|w| to_segment(&p, &w[0], &w[1]))
                    .fold(f64::INFINITY, f64::min);
                max_track = max_track.max(d);
            }
        }
        if armed_once && snap_before && !fl.commander().armed() {
            // Disarmed: give it a moment on the ground, then stop.
            break;
        }
        if t > timeout {
            reasons.push(format!("timed out after {timeout:.0} s of simulated time"));
            break;
        }
    }
    // After a failsafe the vehicle may have been stopped in the air: let it come to rest and
    // see how it came down.
    let mut impact_speed = 0.0f64;
    if injecting && diverged.is_none() {
        let end = t + 5.0;
        while t < end {
            match hal.wait_tick() {
                Ok(tick) => t = tick.now.as_secs_f64(),
                Err(t3_hal::HalError::Sim(e)) => {
                    diverged = Some(e.to_string());
                    break;
                }
                Err(e) => return Err(e.into()),
            }
            let cmd = t3_hal::types::ActuatorCommand::Disarmed;
            hal.write_actuators(&cmd)?;
            let v = hal.world().truth().fp.velocity_ned;
            impact_speed = impact_speed.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
            if let Some(last) = track.last_mut() {
                let p = hal.world().truth().fp.position_ned;
                *last = (t, V3::new(p[0], p[1], p[2]));
            }
        }
    }
    let final_tilt =
        tilt_deg(&hal.world().truth().fp.rotation).max(tilt_deg(&hal.world().truth().tgp.rotation));
    let terminated = failsafes
        .iter()
        .any(|(_, _, a)| *a == t3_vehicle::failsafe::Action::Disarm);
    let crashed = injecting && (final_tilt > 45.0 || impact_speed > 3.0);
    if crashed && !terminated {
        reasons.push(format!(
            "crashed: {impact_speed:.1} m/s after the disarm, {final_tilt:.0}° tilt at rest"
        ));
    }
    if let Some(e) = diverged {
        reasons.push(format!("the vehicle left the model's domain: {e}"));
    }
    let final_position = track.last().map_or(V3::zeros(), |(_, p)| *p);
    // Faults the vehicle flew through without a failsafe, where it may: judged on the mission.
    let absorbed = injecting
        && failsafes.is_empty()
        && opts
            .faults
            .iter()
            .all(|f| f.absorbable() && !faults_seen.contains(f.expected()));
    let injecting = injecting && !absorbed;
    if injecting {
        // Judged on the failsafe, not on the mission.
        for f in &opts.faults {
            let want = f.expected();
            if !faults_seen.contains(want) {
                reasons.push(format!(
                    "the {} failsafe did not fire after the fault at {:.1} s",
                    want.name(),
                    f.at
                ));
            }
        }
        let returned = failsafes
            .iter()
            .map(|(_, _, a)| *a)
            .max()
            .is_some_and(|a| a == t3_vehicle::failsafe::Action::Return);
        // Return goes to the nearest of home and the rally points.
        let from_return_point = plan
            .rally
            .iter()
            .map(|r| {
                let n = frame_home.to_ned(&GeoPoint {
                    lat_deg: r.lat(),
                    lon_deg: r.lon(),
                    alt_m: home.alt_m,
                });
                (final_position.xy() - nalgebra::Vector2::new(n[0], n[1])).norm()
            })
            .fold(final_position.xy().norm(), f64::min);
        if returned && from_return_point > 3.0 {
            reasons.push(format!(
                "returned, but landed {from_return_point:.1} m from home and the rally points"
            ));
        }
    }
    if !completed && !injecting {
        reasons.push("the mission did not complete".into());
    }
    let waypoints: Vec<WaypointResult> = nav
        .iter()
        .enumerate()
        .map(|(k, (seq, it))| WaypointResult {
            seq: *seq,
            reached_at: reached_at[k],
            error_m: closest[k],
            acceptance_m: if it.params[1].is_finite() && it.params[1] > 0.0 {
                f64::from(it.params[1])
            } else {
                t3_mission::executor::DEFAULT_ACCEPTANCE
            },
        })
        .collect();
    for w in waypoints.iter().filter(|_| !injecting) {
        if w.reached_at.is_none() || w.error_m > w.acceptance_m {
            reasons.push(format!(
                "waypoint {} not reached within {:.1} m (closest {:.2} m)",
                w.seq, w.acceptance_m, w.error_m
            ));
        }
    }
    if fl.commander().armed() || !fl.commander().landed() {
        reasons.push("not landed and disarmed at the end".into());
    }
    if let Some(f) = failsafe.filter(|_| !injecting) {
        reasons.push(format!("failsafe: {f}"));
    }
    if !fence.is_empty() {
        let breach = track.iter().find(|(_, p)| !fence.allows(p[0], p[1]));
        if let Some((at, p)) = breach {
            reasons.push(format!(
                "geofence breached at {at:.1} s ({:.1} m N, {:.1} m E)",
                p[0], p[1]
            ));
        }
    }
    if max_track > opts.corridor_m && !injecting {
        reasons.push(format!(
            "left the {:.2} m corridor: {max_track:.2} m from the planned track",
            opts.corridor_m
        ));
    }
    if opts.fuselage == FuselageMode::Level && max_fp_level > opts.level_tilt_deg && !injecting {
        reasons.push(format!(
            "fuselage tilted {max_fp_level:.2}° in level mode (limit {:.1}°)",
            opts.level_tilt_deg
        ));
    }
    // The log is complete when its thread has written and closed it.
    if let Some((l, handle)) = logger {
        drop(l);
        let _ = handle.join();
    }
    Ok(RunResult {
        passed: reasons.is_empty(),
        reasons,
        sim_time_s: t,
        waypoints,
        max_fuselage_tilt_deg: max_fp,
        max_level_tilt_deg: max_fp_level,
        max_tgp_tilt_deg: max_tgp,
        max_track_error_m: max_track,
        energy_wh: energy_j / 3600.0,
        track,
        planned,
        samples,
        failsafes,
        faults_seen,
        events,
        final_position,
        impact_speed,
        crashed,
    })
}
