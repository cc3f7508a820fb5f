//! The executor flying a point-mass vehicle that moves straight to where it is told.

use std::sync::Arc;

use nalgebra::Vector3;
use t3_hal::geo::{GeoPoint, LocalFrame};
use t3_mission::{Context, Executor, MissionItem, Nav, Progress, VehicleState, cmd, frame};

type V3 = Vector3<f64>;

const HOME: GeoPoint = GeoPoint {
    lat_deg: 47.397742,
    lon_deg: 8.545594,
    alt_m: 488.0,
};

fn ctx() -> Context {
    Context {
        frame: LocalFrame::new(HOME),
        home: V3::zeros(),
        utc: None,
    }
}

fn wp_at(north: f64, east: f64, alt: f32) -> MissionItem {
    let g = LocalFrame::new(HOME).to_geo(&[north, east, 0.0]);
    MissionItem::waypoint(g.lat_deg, g.lon_deg, alt)
}

fn do_item(command: u16, params: [f32; 4]) -> MissionItem {
    MissionItem {
        frame: frame::MISSION,
        command,
        current: false,
        autocontinue: true,
        params,
        x: 0,
        y: 0,
        z: 0.0,
    }
}

/// Flies until complete (or `t_max`): the vehicle moves at 5 m/s towards the target.
fn fly(ex: &mut Executor, t_max: f64) -> (f64, Vec<u16>, V3) {
    let c = ctx();
    let mut v = VehicleState {
        position: V3::new(0.0, 0.0, -5.0),
        landed: false,
    };
    let mut seen = 0u64;
    let mut order = Vec::new();
    let dt = 0.05;
    let mut t = 0.0;
    while t < t_max && ex.progress() != Progress::Complete {
        let nav = ex.update(t, &c, &v);
        let (count, ring) = ex.reached();
        for k in seen..count {
            order.push(ring[16 - (count - k) as usize]);
        }
        seen = count;
        let target = match nav {
            Nav::Goto { position, .. } | Nav::Takeoff { position } => Some(position),
            Nav::Land { position } => Some(V3::new(position[0], position[1], 0.0)),
            _ => None,
        };
        if let Some(p) = target {
            let d = p - v.position;
            let step = (5.0_f64 * dt).min(d.norm());
            if d.norm() > 1e-9 {
                v.position += d.normalize() * step;
            }
            v.landed = matches!(nav, Nav::Land { .. }) && v.position[2] > -0.01;
        }
        t += dt;
    }
    (t, order, v.position)
}

#[test]
fn waypoints_and_speed_items_are_reached_in_order_and_complete() {
    let items: Arc<[MissionItem]> = Arc::from(vec![
        wp_at(30.0, 0.0, 5.0),
        do_item(cmd::DO_CHANGE_SPEED, [1.0, 3.0, -1.0, 0.0]),
        wp_at(30.0, 30.0, 5.0),
        do_item(cmd::DO_CHANGE_SPEED, [1.0, 4.0, -1.0, 0.0]),
        wp_at(0.0, 30.0, 8.0),
    ]);
    let mut ex = Executor::new(items);
    assert_eq!(ex.progress(), Progress::NotStarted);
    let (t, order, end) = fly(&mut ex, 100.0);
    assert_eq!(ex.progress(), Progress::Complete);
    assert_eq!(order, vec![0, 1, 2, 3, 4]);
    assert_eq!(ex.speed(), Some(4.0));
    // 30 + 30 + ~30 m at 5 m/s, less the acceptance radius.
    assert!((17.0..20.0).contains(&t), "{t}");
    assert!((end - V3::new(0.0, 30.0, -8.0)).norm() < 1.01, "{end}");
}

#[test]
fn jump_repeats_loiter_time_waits_and_land_ends_it() {
    let mut loiter = wp_at(10.0, 0.0, 5.0);
    loiter.command = cmd::NAV_LOITER_TIME;
    loiter.params = [3.0, 0.0, 0.0, 0.0];
    let mut land = wp_at(0.0, 0.0, 0.0);
    land.command = cmd::NAV_LAND;
    let items: Arc<[MissionItem]> = Arc::from(vec![
        wp_at(0.0, 10.0, 5.0),
        loiter,
        do_item(cmd::DO_JUMP, [0.0, 2.0, 0.0, 0.0]),
        land,
    ]);
    let mut ex = Executor::new(items);
    let (t, order, end) = fly(&mut ex, 200.0);
    assert_eq!(ex.progress(), Progress::Complete);
    // Three rounds (the first and two repeats), then the landing.
    assert_eq!(order, vec![0, 1, 2, 0, 1, 2, 0, 1, 2, 3]);
    // Each round: 3 s of loitering.
    assert!(t > 9.0 + 3.0 * 2.0 * 10.0 / 5.0, "{t}");
    assert!(end[2].abs() < 0.01 && end.xy().norm() < 1.0, "{end}");
}

#[test]
fn set_current_skips_ahead() {
    let items: Arc<[MissionItem]> = Arc::from(vec![wp_at(50.0, 0.0, 5.0), wp_at(0.0, 5.0, 5.0)]);
    let mut ex = Executor::new(items);
    assert!(ex.set_current(1));
    assert!(!ex.set_current(2));
    let (_, order, _) = fly(&mut ex, 30.0);
    assert_eq!(order, vec![1]);
}

#[test]
fn roi_and_home_items() {
    let mut roi = wp_at(50.0, 50.0, 0.0);
    roi.command = cmd::DO_SET_ROI_LOCATION;
    let mut home_here = do_item(cmd::DO_SET_HOME, [1.0, 0.0, 0.0, 0.0]);
    home_here.frame = frame::MISSION;
    let items: Arc<[MissionItem]> = Arc::from(vec![
        roi,
        wp_at(10.0, 0.0, 5.0),
        home_here,
        do_item(cmd::DO_SET_ROI_NONE, [0.0; 4]),
    ]);
    let mut ex = Executor::new(items);
    let c = ctx();
    let v = VehicleState {
        position: V3::new(0.0, 0.0, -5.0),
        landed: false,
    };
    ex.update(0.0, &c, &v);
    let r = ex.roi().expect("an ROI");
    assert!(
        (r.xy() - nalgebra::Vector2::new(50.0, 50.0)).norm() < 0.01,
        "{r}"
    );
    let at_wp = VehicleState {
        position: V3::new(10.0, 0.0, -5.0),
        landed: false,
    };
    ex.update(1.0, &c, &at_wp);
    assert_eq!(ex.take_home(), Some(at_wp.position), "DO_SET_HOME 1: here");
    assert_eq!(ex.take_home(), None);
    assert_eq!(ex.roi(), None, "cleared");
    assert_eq!(ex.progress(), Progress::Complete);
}

fn step(ex: &mut Executor, t: f64, p: V3, landed: bool) -> Nav {
    ex.update(
        t,
        &ctx(),
        &VehicleState {
            position: p,
            landed,
        },
    )
}

#[test]
fn takeoff_delays_posture_loiter_and_return() {
    let mut takeoff = wp_at(0.0, 0.0, 6.0);
    takeoff.command = cmd::NAV_TAKEOFF;
    takeoff.x = 0;
    takeoff.y = 0;
    let mut unlim = wp_at(5.0, 0.0, 6.0);
    unlim.command = cmd::NAV_LOITER_UNLIM;
    let items: Arc<[MissionItem]> = Arc::from(vec![
        takeoff,
        do_item(cmd::NAV_DELAY, [2.0, -1.0, -1.0, -1.0]),
        do_item(
            cmd::DO_GIMBAL_MANAGER_PITCHYAW,
            [-20.0, 0.0, f32::NAN, f32::NAN],
        ),
        do_item(cmd::CONDITION_DELAY, [1.0, 0.0, 0.0, 0.0]),
        do_item(cmd::DO_MOUNT_CONTROL, [-10.0, 5.0, 0.0, 0.0]),
        do_item(cmd::NAV_RETURN_TO_LAUNCH, [0.0; 4]),
        unlim,
    ]);
    let mut ex = Executor::new(items);
    let ground = V3::new(0.0, 0.0, 0.0);
    // Take-off from the ground to 6 m above home, here (0/0 means "here").
    match step(&mut ex, 0.0, ground, true) {
        Nav::Takeoff { position } => assert!(
            (position - V3::new(0.0, 0.0, -6.0)).norm() < 1e-6,
            "{position}"
        ),
        n => panic!("{n:?}"),
    }
    let up = V3::new(0.0, 0.0, -6.0);
    // Reached at height: the delay holds for 2 s.
    assert_eq!(
        step(&mut ex, 10.0, up, false),
        Nav::Takeoff { position: up }
    );
    assert_eq!(ex.current(), 1);
    step(&mut ex, 11.0, up, false);
    assert_eq!(ex.current(), 1, "still delaying");
    // After the delay: the gimbal item, then the condition delay holds 1 s more.
    step(&mut ex, 12.1, up, false);
    assert_eq!(ex.current(), 3);
    let (roll, pitch) = ex.take_posture().expect("a posture");
    assert!(roll.abs() < 1e-9 && (pitch - (-20f64).to_radians()).abs() < 1e-9);
    // The mount item, then Return until landed.
    assert_eq!(step(&mut ex, 13.2, up, false), Nav::ReturnToLaunch);
    let (roll, pitch) = ex.take_posture().expect("the mount's posture");
    assert!((roll - 5f64.to_radians()).abs() < 1e-9 && (pitch + 10f64.to_radians()).abs() < 1e-9);
    assert_eq!(step(&mut ex, 20.0, up, false), Nav::ReturnToLaunch);
    // Landed (a second on the ground): the loiter item, which never ends.
    let nav = step(&mut ex, 40.0, ground, true);
    assert!(matches!(nav, Nav::Goto { next: None, .. }), "{nav:?}");
    let at = V3::new(5.0, 0.0, -6.0);
    for k in 0..100 {
        step(&mut ex, 41.0 + f64::from(k), at, false);
    }
    assert_eq!(ex.progress(), Progress::Active, "an unlimited loiter");
    assert_eq!(ex.current(), 6);
}

#[test]
fn a_waypoint_without_hold_is_passed_through_towards_the_next() {
    let mut held = wp_at(20.0, 20.0, 5.0);
    held.params[0] = 2.0;
    let items: Arc<[MissionItem]> = Arc::from(vec![
        wp_at(20.0, 0.0, 5.0),
        do_item(cmd::DO_CHANGE_SPEED, [1.0, 3.0, -1.0, 0.0]),
        held,
        wp_at(0.0, 0.0, 5.0),
    ]);
    let mut ex = Executor::new(items);
    let start = V3::new(0.0, 0.0, -5.0);
    match step(&mut ex, 0.0, start, false) {
        // Through item 0 towards item 2 (past the speed item).
        Nav::Goto { next: Some(n), .. } => {
            assert!((n - V3::new(20.0, 20.0, -5.0)).norm() < 0.01, "{n}")
        }
        n => panic!("{n:?}"),
    }
    // Item 2 holds 2 s: no pass-through there; the last item has none to pass to.
    step(&mut ex, 1.0, V3::new(20.0, 0.0, -5.0), false);
    assert!(matches!(
        step(&mut ex, 1.1, V3::new(20.0, 0.0, -5.0), false),
        Nav::Goto { next: None, .. }
    ));
    step(&mut ex, 2.0, V3::new(20.0, 20.0, -5.0), false);
    step(&mut ex, 4.5, V3::new(20.0, 20.0, -5.0), false);
    assert_eq!(ex.current(), 3);
    assert!(matches!(
        step(&mut ex, 4.6, V3::new(20.0, 20.0, -5.0), false),
        Nav::Goto { next: None, .. }
    ));
}

#[test]
fn seconds_until_a_time_of_day() {
    use t3_mission::executor::seconds_until;
    let day = 86_400.0;
    let noon = 20_000.0 * day + 12.0 * 3600.0; // 12:00:00 UTC on some day
    assert_eq!(seconds_until(noon, 12.0, 30.0, 0.0), 1800.0);
    assert_eq!(seconds_until(noon, 12.0, 0.0, 0.0), 0.0, "now is the time");
    assert_eq!(
        seconds_until(noon, 11.0, 0.0, 0.0),
        23.0 * 3600.0,
        "tomorrow"
    );
    assert_eq!(seconds_until(noon + 10.0, -1.0, -1.0, 30.0), 20.0);
    assert_eq!(seconds_until(noon + 40.0, -1.0, -1.0, 30.0), 50.0);
    assert_eq!(seconds_until(noon, -1.0, 15.0, 0.0), 900.0);
    assert_eq!(seconds_until(noon + 1000.0, -1.0, 15.0, 0.0), 3500.0);
    // Any minute of an hour: within it the next matching second, before it its start.
    assert_eq!(seconds_until(noon + 65.0, 12.0, -1.0, 10.0), 5.0);
    assert_eq!(seconds_until(noon, 13.0, -1.0, 0.0), 3600.0);
    assert_eq!(
        seconds_until(noon + 3595.0, 12.0, -1.0, 10.0),
        23.0 * 3600.0 + 15.0
    );
}

#[test]
fn nav_delay_waits_for_a_time_of_day_when_there_is_a_clock() {
    let delay_until = |h: f32, m: f32, s: f32| do_item(cmd::NAV_DELAY, [-1.0, h, m, s]);
    let items: Arc<[MissionItem]> = vec![
        wp_at(0.0, 0.0, 5.0),
        delay_until(-1.0, -1.0, 30.0),
        wp_at(5.0, 0.0, 5.0),
    ]
    .into();
    let here = V3::new(0.0, 0.0, -5.0);
    // The clock reads 00:00:10 at t = 0: the delay ends at 00:00:30, t = 20 s.
    let with_clock = |t: f64| Context {
        utc: Some(10.0 + t),
        ..ctx()
    };
    let mut ex = Executor::new(items.clone());
    let v = VehicleState {
        position: here,
        landed: false,
    };
    let mut t = 0.0;
    let mut left_delay = None;
    while t < 60.0 {
        ex.update(t, &with_clock(t), &v);
        if ex.current() == 2 && left_delay.is_none() {
            left_delay = Some(t);
        }
        t += 0.1;
    }
    let left = left_delay.expect("the delay ends");
    assert!((left - 20.0).abs() < 0.15, "left the delay at {left}");
    // Without a clock it does not wait.
    let mut ex = Executor::new(items);
    ex.update(0.0, &ctx(), &v);
    ex.update(0.1, &ctx(), &v);
    assert_eq!(ex.current(), 2);
    // Out-of-range times are refused.
    let bad = [
        delay_until(24.0, 0.0, 0.0),
        delay_until(1.0, 60.0, 0.0),
        delay_until(1.0, 0.0, -1.0),
    ];
    for (k, item) in bad.iter().enumerate() {
        let e = t3_mission::validate_item(t3_mission::MissionType::Mission, 0, item).unwrap_err();
        assert!(
            e.to_string().contains(&format!("parameter {}", k + 2)),
            "{e}"
        );
    }
}
