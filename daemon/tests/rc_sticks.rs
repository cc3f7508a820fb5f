//! Flying from an RC receiver's sticks: the simulator's receiver (CRSF-paced frames, AETR
//! channels) read by the daemon's own flight loop in lockstep, in Position mode — throttle up
//! takes off, pitch and roll set the velocity over the ground, centred sticks hold.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_daemon::commander::{FlightMode, Outcome, RcSticks, Request};
use t3_daemon::runtime::FlightLoop;
use t3_hal::Hal;
use t3_hal::sim::{RC_CENTRED, SimHal, SimHalConfig};

/// The sticks: roll, pitch, throttle, yaw in µs on channels 1–4.
fn sticks(roll: u16, pitch: u16, throttle: u16, yaw: u16) -> [u16; 16] {
    let mut c = RC_CENTRED;
    c[..4].copy_from_slice(&[roll, pitch, throttle, yaw]);
    c
}

#[test]
fn position_mode_flies_from_the_rc_sticks() {
    let vehicle = t3_daemon::scenario::scenario_vehicle(
        &t3_config::Vehicle::default(),
        t3_daemon::scenario::GnssGrade::Rtk,
    );
    let mut hal = SimHal::new(
        &vehicle,
        SimHalConfig {
            rc_receiver: true,
            ..SimHalConfig::default()
        },
    )
    .unwrap();
    let mut fl = FlightLoop::new(&vehicle);
    fl.set_rc_sticks(Some(RcSticks::default()));
    let mut armed_at = None;
    // (from, until, sticks): the script, relative to the arming.
    let script = [
        (0.0, 4.0, sticks(1500, 1500, 1900, 1500)), // throttle up: take off, climb
        (4.0, 6.0, sticks(1500, 1500, 1500, 1500)), // centred: hold
        (6.0, 11.0, sticks(1500, 1800, 1500, 1500)), // pitch forward: fly north
        (11.0, 15.0, sticks(1500, 1500, 1500, 1500)), // centred: stop
        (15.0, 20.0, sticks(1800, 1500, 1500, 1500)), // roll right: fly east
        (20.0, 24.0, sticks(1500, 1500, 1500, 1500)),
    ];
    // The last instant of each step: what the sticks did.
    let mut seen = [None; 6];
    loop {
        let tick = hal.wait_tick().unwrap();
        let t = tick.now.as_secs_f64();
        let mut end = false;
        fl.step_with(&tick, &mut hal, |fl, hal| {
            if armed_at.is_none() && fl.core().estimate().healthy && fl.core().origin().is_some() {
                assert_eq!(
                    fl.request(Request::SetMode(FlightMode::Position)),
                    Outcome::Accepted
                );
                assert_eq!(fl.request(Request::Arm { force: false }), Outcome::Accepted);
                armed_at = Some(t);
            }
            if let Some(t0) = armed_at {
                let s = t - t0;
                let Some(step) = script.iter().position(|(a, b, _)| (*a..*b).contains(&s)) else {
                    end = true;
                    return;
                };
                hal.set_rc_channels(script[step].2);
                let truth = hal.world().truth();
                let (v, p) = (truth.fp.velocity_ned, truth.fp.position_ned);
                seen[step] = Some(([v[0], v[1], v[2]], -p[2]));
            }
        })
        .unwrap();
        if end {
            break;
        }
        assert!(t < 120.0, "never ready to arm");
    }
    let seen = seen.map(|s| s.expect("every step flown"));
    for (step, (v, h)) in seen.iter().enumerate() {
        println!(
            "step {step}: velocity N {:.2} E {:.2} D {:.2} m/s, height {h:.2} m",
            v[0], v[1], v[2]
        );
    }
    let at = |k: usize| seen[k];
    let (_, climbed) = at(0);
    assert!(climbed > 1.0, "throttle up took off: {climbed:.2} m");
    assert_eq!(
        fl.commander().mode(),
        FlightMode::Position,
        "still in Position"
    );
    let (v, _) = at(2);
    assert!(
        v[0] > 1.0 && v[1].abs() < 0.3,
        "pitch forward flies north: {v:?}"
    );
    let (v, _) = at(3);
    assert!(v[0].abs() < 0.3 && v[1].abs() < 0.3, "centred stops: {v:?}");
    let (v, _) = at(4);
    assert!(
        v[1] > 1.0 && v[0].abs() < 0.3,
        "roll right flies east: {v:?}"
    );
    let (v, h) = at(5);
    assert!(v.iter().all(|x| x.abs() < 0.3), "centred holds: {v:?}");
    assert!(
        (h - climbed).abs() < 1.0,
        "throttle centred holds the height: {h:.2} m"
    );
    assert!(fl.commander().armed());
}

#[test]
fn the_channel_map_reverses_ignores_jitter_and_refuses_garbage() {
    let frame = |channels: [u16; 16], count: u8| t3_hal::types::RcInput {
        t: Default::default(),
        channels,
        count,
        link_quality: 100,
        failsafe: false,
    };
    let map = RcSticks::default();
    let i = map
        .input(&frame(sticks(1750, 1250, 1000, 1505), 16))
        .unwrap();
    assert_eq!(
        (i.y, i.x, i.z, i.r),
        (0.5, -0.5, 0.0, 0.0),
        "AETR, 5 µs of jitter centred"
    );
    let reversed = RcSticks {
        channels: [4, 3, 2, 1],
        reversed: [true, false, false, false],
    };
    let i = reversed
        .input(&frame(sticks(1750, 2000, 1500, 1000), 16))
        .unwrap();
    assert_eq!((i.y, i.x, i.z, i.r), (1.0, 0.0, 1.0, 0.5));
    assert!(
        map.input(&frame(sticks(1500, 1500, 1000, 1500), 3))
            .is_none(),
        "no channel 4"
    );
    assert!(
        map.input(&frame(sticks(3000, 1500, 1000, 1500), 16))
            .is_none(),
        "3000 µs"
    );
    assert!(
        map.input(&frame(sticks(0, 1500, 1000, 1500), 16)).is_none(),
        "0 µs"
    );
}
