//! The fuzz targets' corpus and the inputs that once crashed them (`fuzz/corpus/TARGET/`,
//! `fuzz/regressions/TARGET/`), run through the same entry points in the normal test suite: a
//! finding fixed stays fixed without the fuzzer. `T3_UPDATE_FUZZ_CORPUS=1` rewrites the seeds
//! (valid inputs made by the encoders, the example plans and the configurations).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};

use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::fuzzing::Harness;
use t3_hal::serial::fuzzing::{CODECS, Codec};

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz")
}

fn codec_name(c: Codec) -> String {
    format!("codec_{}", format!("{c:?}").to_lowercase())
}

/// Every file of the corpus and the regressions of `target`.
fn inputs(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for kind in ["corpus", "regressions"] {
        let dir = fuzz_dir().join(kind).join(target);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_file() {
                let bytes = std::fs::read(&p).unwrap();
                out.push((p, bytes));
            }
        }
    }
    out.sort();
    out
}

/// The seeds of each target: valid inputs, so that the fuzzer starts deep in each format.
fn seeds() -> Vec<(String, String, Vec<u8>)> {
    use t3_hal::serial::*;
    let mut s: Vec<(String, String, Vec<u8>)> = Vec::new();
    let mut put = |t: &str, name: &str, bytes: Vec<u8>| s.push((t.into(), name.into(), bytes));
    // Codecs: the first byte is the chunk size.
    let with_chunk = |chunk: u8, mut b: Vec<u8>| {
        b.insert(0, chunk);
        b
    };
    let mut dxl_stream = dxl::status_packet(1, 0, &2048i32.to_le_bytes());
    dxl_stream.extend(dxl::status_packet(2, 0x80, &[]));
    put("codec_dxl", "status", with_chunk(3, dxl_stream));
    put(
        "codec_maestro",
        "targets",
        maestro::set_multiple_targets(0, &[1000.0, 1500.0, 2000.0, 1200.0]),
    );
    let vn_out = vn::Output {
        mask: 0,
        ..Default::default()
    };
    put("codec_vn", "binary", with_chunk(7, vn::encode(&vn_out)));
    put(
        "codec_vn",
        "ascii",
        with_chunk(5, vn::command("VNRRG,75").into_bytes()),
    );
    put(
        "codec_ubx",
        "nav_pvt",
        with_chunk(9, ubx::frame(0x01, 0x07, &[0u8; 92])),
    );
    put(
        "codec_crsf",
        "channels",
        with_chunk(4, crsf::channels_frame(&[992; 16])),
    );
    put(
        "codec_nmea",
        "gga_rmc",
        with_chunk(
            11,
            b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n\
$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A\r\n"
                .to_vec(),
        ),
    );
    put(
        "codec_sbus",
        "frame",
        with_chunk(
            6,
            sbus::encode(&sbus::Frame {
                channels: [992; 16],
                frame_lost: false,
                failsafe: false,
            })
            .to_vec(),
        ),
    );
    put("codec_sts", "ping", with_chunk(2, sts::ping(1)));
    put("codec_vesc", "duty", with_chunk(3, vesc::set_duty(0.25)));
    // The plans and configurations of the repository.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for e in std::fs::read_dir(root.join("examples/missions")).unwrap() {
        let p = e.unwrap().path();
        if p.extension()
            .is_some_and(|x| x == "plan" || x == "waypoints")
        {
            put(
                "plan",
                p.file_name().unwrap().to_str().unwrap(),
                std::fs::read(&p).unwrap(),
            );
        }
    }
    put(
        "config",
        "packaging.toml",
        std::fs::read(root.join("packaging/t3d.toml")).unwrap(),
    );
    put(
        "config",
        "signing.toml",
        b"[mavlink.signing]\nrequire = true\n[[links]]\ntype = \"udp\"\nbind = \"0.0.0.0:14550\"\nmode = \"gcs\"\nsigning = \"sign\"\nsecure = true\n".to_vec(),
    );
    // MAVLink: a ground station's session as script steps.
    let h = Harness::new();
    let cmd = |command, p1: f32| {
        MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
            command,
            param1: p1,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        })
    };
    let session = [
        MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA::default()),
        cmd(mav::MavCmd::MAV_CMD_REQUEST_MESSAGE, 148.0),
        MavMessage::PARAM_REQUEST_LIST(mav::PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        }),
        MavMessage::MISSION_COUNT(mav::MISSION_COUNT_DATA {
            count: 2,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
        MavMessage::MISSION_ITEM_INT(mav::MISSION_ITEM_INT_DATA {
            seq: 0,
            target_system: 1,
            target_component: 1,
            x: 473_977_420,
            y: 85_455_940,
            z: 10.0,
            command: mav::MavCmd::MAV_CMD_NAV_TAKEOFF,
            frame: mav::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            ..Default::default()
        }),
        cmd(mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0),
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(mav::SET_POSITION_TARGET_LOCAL_NED_DATA {
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
        MavMessage::LOG_REQUEST_LIST(mav::LOG_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            start: 0,
            end: 0xFFFF,
        }),
    ];
    let mut script = Vec::new();
    for m in &session {
        script.extend(t3_daemon::link::fuzzing::script_step(&h, m, 255, 190));
    }
    put("mavlink_inbound", "session", script);
    let mut raw = Vec::new();
    for m in &session {
        mavlink::write_v2_msg(&mut raw, mavlink::MavHeader::default(), m).unwrap();
    }
    put("mavlink_raw", "session", raw);
    // MAVLink FTP: a client's session (list, open, read, burst, write, rename, CRC, traversal).
    let ftp_step = |flags: u8, opcode: u8, session: u8, offset: u32, data: &[u8]| {
        let mut v = vec![flags];
        v.extend_from_slice(
            &t3_daemon::link::ftp::Payload::request(0, opcode, session, offset, data).encode(),
        );
        v
    };
    use t3_daemon::link::ftp::op;
    let mut ftp = Vec::new();
    for (k, step) in [
        ftp_step(0, op::LIST_DIRECTORY, 0, 0, b"/"),
        ftp_step(0, op::OPEN_FILE_RO, 0, 0, b"/log/a.ulg"),
        ftp_step(0, op::READ_FILE, 0, 239, &[]),
        ftp_step(0, op::BURST_READ_FILE, 0, 0, &[]),
        ftp_step(0, op::CREATE_FILE, 0, 0, b"/files/x"),
        ftp_step(0, op::WRITE_FILE, 1, 0, b"data"),
        ftp_step(0, op::RENAME, 0, 0, b"/files/x\0/files/../y"),
        ftp_step(0, op::CALC_FILE_CRC32, 0, 0, b"/component/general.json"),
        ftp_step(1, op::REMOVE_FILE, 0, 0, b"/log/a.ulg"),
        ftp_step(0, op::RESET_SESSIONS, 0, 0, &[]),
    ]
    .into_iter()
    .enumerate()
    {
        let mut step = step;
        step[1..3].copy_from_slice(&(k as u16 * 2).to_le_bytes());
        ftp.extend(step);
    }
    put("ftp_server", "session", ftp);
    s
}

#[test]
fn the_seeds_are_in_the_corpus() {
    let update = std::env::var_os("T3_UPDATE_FUZZ_CORPUS").is_some();
    for (target, name, bytes) in seeds() {
        let path = fuzz_dir()
            .join("corpus")
            .join(&target)
            .join(format!("seed-{name}"));
        if update {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &bytes).unwrap();
        } else {
            assert_eq!(
                std::fs::read(&path).ok().as_deref(),
                Some(&bytes[..]),
                "{} is stale: T3_UPDATE_FUZZ_CORPUS=1 cargo test -p t3-daemon --test fuzz_regressions",
                path.display()
            );
        }
    }
}

#[test]
fn every_codec_input_decodes_without_a_panic() {
    for c in CODECS {
        let all = inputs(&codec_name(c));
        assert!(!all.is_empty(), "no corpus for {}", codec_name(c));
        for (_, bytes) in all {
            t3_hal::serial::fuzzing::decode(c, &bytes);
        }
    }
}

#[test]
fn every_plan_and_config_input_reads_without_a_panic() {
    for (_, bytes) in inputs("plan") {
        t3_daemon::fuzzing::plan(&bytes);
    }
    for (_, bytes) in inputs("config") {
        t3_daemon::fuzzing::config(&bytes);
    }
}

#[test]
fn every_mavlink_input_is_handled_without_a_panic() {
    for (_, bytes) in inputs("mavlink_inbound") {
        Harness::new().feed_script(&bytes);
    }
    for (_, bytes) in inputs("mavlink_raw") {
        Harness::new().feed_raw(&bytes);
    }
}

#[test]
fn every_ftp_input_is_served_without_a_panic_or_an_escape() {
    let all = inputs("ftp_server");
    assert!(!all.is_empty(), "no corpus for ftp_server");
    for (_, bytes) in all {
        t3_daemon::fuzzing::ftp(&bytes);
    }
}
