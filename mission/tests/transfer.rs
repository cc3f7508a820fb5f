//! The mission transfer protocol, driven as a ground station would drive it.

use t3_mission::transfer::{MAX_RETRIES, RETRY_INTERVAL};
use t3_mission::{
    MissionItem, MissionServer, MissionType, Outgoing, Partner, TransferResult, cmd, frame,
};

const GCS: Partner = Partner {
    system: 255,
    component: 190,
};
const OTHER: Partner = Partner {
    system: 245,
    component: 190,
};

fn wp(i: i32) -> MissionItem {
    MissionItem::waypoint(47.3977 + f64::from(i) * 1e-4, 8.5456, 5.0)
}

fn speed(v: f32) -> MissionItem {
    MissionItem {
        frame: frame::MISSION,
        command: cmd::DO_CHANGE_SPEED,
        current: false,
        autocontinue: true,
        params: [1.0, v, -1.0, 0.0],
        x: 0,
        y: 0,
        z: 0.0,
    }
}

fn requested(out: &[Outgoing<u8>]) -> Option<u16> {
    match out {
        [Outgoing::Request { seq, .. }] => Some(*seq),
        _ => None,
    }
}

fn acked(out: &[Outgoing<u8>]) -> Option<TransferResult> {
    match out {
        [Outgoing::Ack { result, .. }] => Some(*result),
        _ => None,
    }
}

/// Uploads `items` completely, answering each request; returns the final ACK.
fn upload(s: &mut MissionServer<u8>, list: MissionType, items: &[MissionItem]) -> TransferResult {
    let mut out = s.on_count(0.0, 1, GCS, list, items.len() as u16);
    loop {
        if let Some(r) = acked(&out) {
            return r;
        }
        let seq = requested(&out).expect("a request or an ack");
        out = s.on_item(0.0, 1, GCS, list, seq, items[usize::from(seq)]);
    }
}

#[test]
fn upload_then_download_returns_the_items_as_stored() {
    let mut s = MissionServer::<u8>::default();
    let items = [wp(0), speed(5.0), wp(1), speed(3.0), wp(2)];
    let id0 = s.id(MissionType::Mission);
    assert_eq!(
        upload(&mut s, MissionType::Mission, &items),
        TransferResult::Accepted
    );
    assert_eq!(&*s.list(MissionType::Mission), &items);
    assert_ne!(s.id(MissionType::Mission), id0);
    assert_eq!(s.take_changed(), vec![MissionType::Mission]);
    assert!(s.take_changed().is_empty());

    let out = s.on_request_list(1, GCS, MissionType::Mission);
    assert!(matches!(out[..], [Outgoing::Count { count: 5, .. }]));
    for (i, it) in items.iter().enumerate() {
        let out = s.on_request(1, GCS, MissionType::Mission, i as u16);
        match &out[..] {
            [Outgoing::Item { seq, item, .. }] => {
                assert_eq!(usize::from(*seq), i);
                assert_eq!(item, it);
            }
            o => panic!("{o:?}"),
        }
    }
    assert_eq!(
        acked(&s.on_request(1, GCS, MissionType::Mission, 5)),
        Some(TransferResult::InvalidSequence)
    );
}

#[test]
fn fence_and_rally_are_lists_of_their_own() {
    let mut s = MissionServer::<u8>::default();
    let vertex = |lat: f64, lon: f64| MissionItem {
        frame: frame::GLOBAL_INT,
        command: cmd::FENCE_POLYGON_VERTEX_INCLUSION,
        current: false,
        autocontinue: false,
        params: [4.0, 0.0, 0.0, 0.0],
        x: (lat * 1e7) as i32,
        y: (lon * 1e7) as i32,
        z: 0.0,
    };
    let fence = [
        vertex(47.39, 8.54),
        vertex(47.40, 8.54),
        vertex(47.40, 8.55),
        vertex(47.39, 8.55),
    ];
    let rally = [MissionItem {
        command: cmd::RALLY_POINT,
        ..wp(3)
    }];
    assert_eq!(
        upload(&mut s, MissionType::Fence, &fence),
        TransferResult::Accepted
    );
    assert_eq!(
        upload(&mut s, MissionType::Rally, &rally),
        TransferResult::Accepted
    );
    assert_eq!(s.list(MissionType::Fence).len(), 4);
    assert_eq!(s.list(MissionType::Rally).len(), 1);
    assert!(s.list(MissionType::Mission).is_empty());
    // A polygon that says 5 vertices but has 4 is refused; the stored fence stays.
    let bad: Vec<_> = fence
        .iter()
        .map(|v| MissionItem {
            params: [5.0, 0.0, 0.0, 0.0],
            ..*v
        })
        .collect();
    assert_eq!(
        upload(&mut s, MissionType::Fence, &bad),
        TransferResult::InvalidParam(1)
    );
    assert_eq!(&*s.list(MissionType::Fence), &fence);
    // A waypoint is not a fence item.
    assert_eq!(
        upload(&mut s, MissionType::Fence, &[wp(0)]),
        TransferResult::Unsupported
    );
    // Clear all: every list empty.
    let out = s.on_clear(1, GCS, None);
    assert_eq!(acked(&out), Some(TransferResult::Accepted));
    for t in MissionType::ALL {
        assert!(s.list(t).is_empty(), "{t}");
    }
}

#[test]
fn silence_is_re_requested_then_given_up_and_the_old_mission_stays() {
    let mut s = MissionServer::<u8>::default();
    let old = [wp(0)];
    assert_eq!(
        upload(&mut s, MissionType::Mission, &old),
        TransferResult::Accepted
    );
    let out = s.on_count(10.0, 1, GCS, MissionType::Mission, 3);
    assert_eq!(requested(&out), Some(0));
    let out = s.on_item(10.0, 1, GCS, MissionType::Mission, 0, wp(5));
    assert_eq!(requested(&out), Some(1));
    // Nothing before the retry interval, then item 1 again, every interval.
    assert!(s.poll(10.0 + RETRY_INTERVAL * 0.5).is_empty());
    let mut t = 10.0;
    let mut re_requests = 0;
    let result = loop {
        t += RETRY_INTERVAL * 1.01;
        let out = s.poll(t);
        if let Some(r) = acked(&out) {
            break r;
        }
        assert_eq!(requested(&out), Some(1));
        re_requests += 1;
        assert!(re_requests <= MAX_RETRIES);
    };
    assert_eq!(re_requests, MAX_RETRIES);
    assert_eq!(result, TransferResult::OperationCancelled);
    assert!(!s.uploading());
    assert_eq!(&*s.list(MissionType::Mission), &old);
    // The partner can start over.
    let new = [wp(7), wp(8)];
    assert_eq!(
        upload(&mut s, MissionType::Mission, &new),
        TransferResult::Accepted
    );
    assert_eq!(&*s.list(MissionType::Mission), &new);
}

#[test]
fn out_of_order_items_duplicates_and_a_second_partner() {
    let mut s = MissionServer::<u8>::default();
    s.on_count(0.0, 1, GCS, MissionType::Mission, 3);
    // Item 2 before item 0: ask for 0 again.
    assert_eq!(
        requested(&s.on_item(0.0, 1, GCS, MissionType::Mission, 2, wp(2))),
        Some(0)
    );
    assert_eq!(
        requested(&s.on_item(0.0, 1, GCS, MissionType::Mission, 0, wp(0))),
        Some(1)
    );
    // A duplicate of item 0 is ignored.
    assert!(
        s.on_item(0.0, 1, GCS, MissionType::Mission, 0, wp(0))
            .is_empty()
    );
    // Another ground station cannot start an upload meanwhile.
    assert_eq!(
        acked(&s.on_count(0.0, 2, OTHER, MissionType::Mission, 1)),
        Some(TransferResult::Denied)
    );
    assert!(
        s.on_item(0.0, 2, OTHER, MissionType::Mission, 1, wp(9))
            .is_empty()
    );
    assert_eq!(
        requested(&s.on_item(0.0, 1, GCS, MissionType::Mission, 1, wp(1))),
        Some(2)
    );
    assert_eq!(
        acked(&s.on_item(0.0, 1, GCS, MissionType::Mission, 2, wp(2))),
        Some(TransferResult::Accepted)
    );
    // The last item again (our ACK was lost): acknowledged again, nothing changes.
    assert_eq!(
        acked(&s.on_item(0.0, 1, GCS, MissionType::Mission, 2, wp(2))),
        Some(TransferResult::Accepted)
    );
    assert_eq!(&*s.list(MissionType::Mission), &[wp(0), wp(1), wp(2)]);
}

#[test]
fn bad_items_are_refused_with_the_matching_result() {
    let mut s = MissionServer::<u8>::default();
    let cases = [
        (
            MissionItem {
                frame: frame::MISSION,
                ..wp(0)
            },
            TransferResult::UnsupportedFrame,
        ),
        (
            MissionItem {
                x: 95 * 10_000_000,
                ..wp(0)
            },
            TransferResult::InvalidParam(5),
        ),
        (
            MissionItem {
                command: 31_000,
                ..wp(0)
            },
            TransferResult::Unsupported,
        ),
        (
            MissionItem {
                z: f32::NAN,
                ..wp(0)
            },
            TransferResult::InvalidParam(7),
        ),
    ];
    for (item, want) in cases {
        assert_eq!(
            upload(&mut s, MissionType::Mission, &[item]),
            want,
            "{item:?}"
        );
    }
    // A DO_JUMP to item 7 of a 2-item mission.
    let jump = MissionItem {
        frame: frame::MISSION,
        command: cmd::DO_JUMP,
        params: [7.0, 1.0, 0.0, 0.0],
        ..wp(0)
    };
    assert_eq!(
        upload(&mut s, MissionType::Mission, &[wp(0), jump]),
        TransferResult::InvalidParam(1)
    );
    assert!(s.list(MissionType::Mission).is_empty());
    // Too many items.
    let mut small = MissionServer::<u8>::new(4);
    assert_eq!(
        acked(&small.on_count(0.0, 1, GCS, MissionType::Mission, 5)),
        Some(TransferResult::NoSpace)
    );
}

/// Hostile numbers in an item are refused with the MAV_MISSION result that names them, and the
/// stored list is left as it was: never a waypoint at 0°N 0°E from a NaN, never 1e30 m.
#[test]
fn impossible_positions_and_altitudes_are_refused_whole() {
    let mut s = MissionServer::<u8>::default();
    assert_eq!(
        upload(&mut s, MissionType::Mission, &[wp(0), wp(1)]),
        TransferResult::Accepted
    );
    let nan_float = MissionItem::from_float_xy(
        cmd::NAV_WAYPOINT,
        frame::GLOBAL_RELATIVE_ALT,
        [0.0; 4],
        f64::NAN,
        f64::NAN,
        5.0,
    );
    assert_ne!((nan_float.x, nan_float.y), (0, 0), "NaN became 0°N 0°E");
    let inf_float = MissionItem::from_float_xy(
        cmd::NAV_WAYPOINT,
        frame::GLOBAL,
        [0.0; 4],
        47.0,
        f64::INFINITY,
        500.0,
    );
    let huge =
        MissionItem::from_float_xy(cmd::NAV_WAYPOINT, frame::GLOBAL, [0.0; 4], 1e30, 8.0, 500.0);
    let mut lat_91 = wp(0);
    lat_91.x = 910_000_000;
    let mut lon_181 = wp(0);
    lon_181.y = 1_810_000_000;
    let mut alt_huge = wp(0);
    alt_huge.z = 1e30;
    let mut alt_inf = wp(0);
    alt_inf.z = f32::NEG_INFINITY;
    let mut home_far = speed(1.0);
    home_far.command = cmd::DO_SET_HOME;
    home_far.frame = frame::GLOBAL_INT;
    home_far.params = [0.0; 4];
    home_far.x = 950_000_000;
    for (what, bad, want) in [
        ("NaN position", nan_float, TransferResult::InvalidParam(5)),
        (
            "infinite longitude",
            inf_float,
            TransferResult::InvalidParam(5),
        ),
        ("latitude 1e30", huge, TransferResult::InvalidParam(5)),
        ("latitude 91", lat_91, TransferResult::InvalidParam(5)),
        ("longitude 181", lon_181, TransferResult::InvalidParam(5)),
        ("altitude 1e30", alt_huge, TransferResult::InvalidParam(7)),
        ("altitude -inf", alt_inf, TransferResult::InvalidParam(7)),
        (
            "home at latitude 95",
            home_far,
            TransferResult::InvalidParam(5),
        ),
    ] {
        assert_eq!(
            upload(&mut s, MissionType::Mission, &[wp(0), bad]),
            want,
            "{what}"
        );
        assert_eq!(
            &s.list(MissionType::Mission)[..],
            &[wp(0), wp(1)][..],
            "{what} changed the stored list"
        );
    }
    // NaN is "here" for a landing, as before.
    let land_here = MissionItem::from_float_xy(
        cmd::NAV_LAND,
        frame::GLOBAL_RELATIVE_ALT,
        [0.0; 4],
        f64::NAN,
        f64::NAN,
        0.0,
    );
    assert_eq!(
        upload(&mut s, MissionType::Mission, &[wp(0), land_here]),
        TransferResult::Accepted
    );
}
