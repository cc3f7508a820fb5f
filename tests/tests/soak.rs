//! Soak: `t3d` flies the square mission for MAVSDK-Python while a second process floods its UDP
//! port with random and mutated-valid MAVLink (about 1,000 datagrams/s, for the whole flight).
//! Asserted: the mission completes and the vehicle lands; the ticks' own work (flight software
//! and simulator step, in CPU time) stays within its 2 ms but for at most one tick in a thousand;
//! the process's memory stays flat (growth under 16 MiB from the start of the flood to the end);
//! the flood was sent. Reported: the longest tick, the wall-clock late ticks.

mod support;

/// Real time: the tick deadline is the vehicle's (2 ms), not a faster-than-life simulation's.
const SPEED: f64 = 1.0;

fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))?
                .split_whitespace()
                .nth(1)?
                .parse()
                .ok()
        })
        .unwrap_or(0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_flies_through_a_flood_of_hostile_mavlink() {
    let plan = support::root().join("../examples/missions/square.plan");
    let path = plan.display().to_string();
    let python = support::venv_python();
    let flooder = std::sync::Arc::new(std::sync::Mutex::new(None));
    let rss_at_start = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let (f2, r2) = (flooder.clone(), rss_at_start.clone());
    let (out, last) = support::fly_client_full(
        "mavsdk_plan.py",
        SPEED,
        12,
        t3_daemon::link::LinkKind::Onboard,
        // As on the vehicle (the packaged service): the flight thread at SCHED_FIFO.
        |cfg| cfg.realtime = true,
        move |peer, daemon| {
            // The flood starts with the client and outlasts it (the test stops it).
            let child = std::process::Command::new(&python)
                .arg(support::root().join("python/flood.py"))
                .args([
                    daemon.to_string(),
                    "120".into(),
                    std::env::var("T3_SOAK_RATE").unwrap_or("1000".into()),
                ])
                .stdout(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            *f2.lock().unwrap() = Some(child);
            r2.store(rss_kib(), std::sync::atomic::Ordering::Relaxed);
            vec![
                peer.to_string(),
                daemon.to_string(),
                SPEED.to_string(),
                path,
            ]
        },
    )
    .await;
    let rss_end = rss_kib();
    let child = flooder.lock().unwrap().take().unwrap();
    // SIGTERM: the flooder reports what it sent.
    let _ = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let flood = child.wait_with_output().unwrap();
    let flood = String::from_utf8_lossy(&flood.stdout);
    println!("{flood}");
    let sent: u64 = flood
        .split_whitespace()
        .nth(1)
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(sent > 20_000, "the flood: {flood}");
    assert!(out.contains("uploaded and read back"), "{out}");
    assert!(out.contains("landed and disarmed"), "{out}");
    let start = rss_at_start.load(std::sync::atomic::Ordering::Relaxed);
    println!(
        "soak: ticks over their 2 ms by the software's own work: {} (longest {} µs); late on \
         the wall clock (the host's stalls included): {}; RSS {} KiB at the flood's start, {} KiB \
         at the end",
        last.tick_work.overruns, last.tick_work.max_us, last.late_ticks, start, rss_end
    );
    // The deadline is the software's to keep: its own work (CPU time) within the period. On a
    // shared virtual machine even CPU time stretches now and then (a tick of 0.2 ms measured at
    // 4 ms once in a while, flood or not), so the bound is one tick in a thousand — a flood that
    // reached the flight thread would overrun it thousands of times. Wall-clock lateness (the
    // host taking the CPU away) is reported: the vehicle's computer runs the flight thread at
    // SCHED_FIFO on a core of its own.
    let ticks = (last.t * 500.0) as u64;
    assert!(
        last.tick_work.overruns <= ticks / 1000,
        "{} of {ticks} ticks overran their period",
        last.tick_work.overruns
    );
    assert!(last.tick_work.max_us > 0, "the work was measured");
    assert!(
        rss_end < start + 16 * 1024,
        "memory grew from {start} to {rss_end} KiB"
    );
}
