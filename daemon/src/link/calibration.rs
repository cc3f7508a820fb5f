//! Sensor calibration (MAV_CMD_PREFLIGHT_CALIBRATION), in PX4's STATUSTEXT protocol that
//! QGroundControl and MAVSDK's Calibration plugin read: `[cal] calibration started: 2 gyro`,
//! `[cal] progress <N>`, `[cal] calibration done: gyro` or `[cal] calibration failed: …`.
//!
//! - **Gyro** (param 1 = 1): the vehicle still on the ground, disarmed, for 2 s of samples of
//!   both IMUs; their means become CAL_GYRO0_* (thrust part) and CAL_GYRO1_* (fuselage).
//! - **Level horizon** (param 5 = 2): standing level, the fuselage IMU's mean specific force
//!   gives its mounting tilt: SENS_BOARD_X_OFF / _Y_OFF.
//! - **Accelerometer** (param 5 = 1) and **magnetometer** (param 2 = 1) need the vehicle turned
//!   by hand through six orientations: started and pending as PX4 says it, then failed, as PX4
//!   fails when the vehicle is not turned (this daemon does not run that procedure).
//!
//! The samples are the raw ones of the snapshots (before any calibration), so a calibration
//! repeated gives the same values. Refused armed; one at a time.

use super::*;

/// Vehicle time a gyro or level calibration averages over, s.
const SPAN_S: f64 = 2.0;
/// The least samples a calibration takes.
const MIN_SAMPLES: usize = 100;
/// A gyro reading this fast on average, or this noisy, is a vehicle that moves, rad/s.
const STILL_RATE: f64 = 0.1;
/// Standing still, the specific force is gravity within this, m/s².
const STILL_ACCEL: f64 = 1.0;

/// What a PREFLIGHT_CALIBRATION asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Gyro,
    Level,
    Accel,
    Mag,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Gyro => "gyro",
            Kind::Level => "level",
            Kind::Accel => "accel",
            Kind::Mag => "mag",
        }
    }
}

/// Starts the calibration `p` asks for and answers the command (the calibration runs on).
pub(super) async fn start(shared: &Shared, p: &[f32; 7]) -> mav::MavResult {
    let is = |v: f32, x: f32| v.is_finite() && (v - x).abs() < 0.5;
    let kind = if is(p[0], 1.0) {
        Kind::Gyro
    } else if is(p[4], 2.0) {
        Kind::Level
    } else if is(p[4], 1.0) || is(p[4], 4.0) {
        Kind::Accel
    } else if is(p[1], 1.0) {
        Kind::Mag
    } else {
        // Ground pressure, radio, airspeed, ESC, cancel: not here.
        return mav::MavResult::MAV_RESULT_UNSUPPORTED;
    };
    if shared.snap().armed {
        say(shared, "[cal] calibration denied: armed").await;
        return mav::MavResult::MAV_RESULT_DENIED;
    }
    let Some(me) = shared.arc() else {
        return mav::MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
    };
    if me
        .calibrating
        .swap(true, std::sync::atomic::Ordering::AcqRel)
    {
        return mav::MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
    }
    tokio::spawn(async move {
        // The ACK goes first; then the texts.
        tokio::time::sleep(Duration::from_millis(50)).await;
        run(&me, kind).await;
        me.calibrating
            .store(false, std::sync::atomic::Ordering::Release);
    });
    mav::MavResult::MAV_RESULT_ACCEPTED
}

/// A STATUSTEXT on every link (as PX4's calibration messages go out).
async fn say(shared: &Shared, text: &str) {
    tracing::info!("{text}");
    let Some(links) = shared.links.get() else {
        return;
    };
    for m in statustext(mav::MavSeverity::MAV_SEVERITY_INFO, text) {
        for l in links {
            l.broadcast(&m).await;
        }
    }
}

async fn run(shared: &Shared, kind: Kind) {
    say(
        shared,
        &format!("[cal] calibration started: 2 {}", kind.name()),
    )
    .await;
    let result = match kind {
        Kind::Gyro | Kind::Level => measure(shared, kind).await,
        Kind::Accel | Kind::Mag => {
            say(shared, "[cal] pending: back front left right up down").await;
            say(shared, "[cal] hold vehicle still on a pending side").await;
            // PX4's words when nobody turns the vehicle (the text fits one STATUSTEXT).
            Err(format!("{}: vehicle not turned", kind.name()))
        }
    };
    match result {
        Ok(()) => say(shared, &format!("[cal] calibration done: {}", kind.name())).await,
        Err(why) => say(shared, &format!("[cal] calibration failed: {why}")).await,
    }
}

/// Averages the IMUs over [`SPAN_S`] of vehicle time and writes the parameters.
async fn measure(shared: &Shared, kind: Kind) -> Result<(), String> {
    let mut rx = shared.snapshot.clone();
    let t0 = rx.borrow().t;
    let (mut n, mut last_t) = (0usize, None);
    let mut sum = [[0.0f64; 3]; 3]; // TGP gyro, FP gyro, FP accel
    let mut sq = [[0.0f64; 3]; 2]; // the gyros' squares
    let mut told = 0;
    loop {
        if tokio::time::timeout(Duration::from_secs(2), rx.changed())
            .await
            .map_or(true, |r| r.is_err())
        {
            return Err("no samples".into());
        }
        let s = *rx.borrow();
        if s.armed {
            return Err("armed".into());
        }
        let (Some(tgp), Some(fp)) = (s.imu_tgp, s.imu_fp) else {
            continue;
        };
        if last_t == Some(fp.t) {
            continue;
        }
        last_t = Some(fp.t);
        n += 1;
        for k in 0..3 {
            sum[0][k] += tgp.gyro_frd[k];
            sum[1][k] += fp.gyro_frd[k];
            sum[2][k] += fp.accel_frd[k];
            sq[0][k] += tgp.gyro_frd[k] * tgp.gyro_frd[k];
            sq[1][k] += fp.gyro_frd[k] * fp.gyro_frd[k];
        }
        let progress = (((s.t - t0) / SPAN_S).clamp(0.0, 1.0) * 100.0) as u32 / 10 * 10;
        if progress > told {
            told = progress;
            say(shared, &format!("[cal] progress <{progress}>")).await;
        }
        if s.t - t0 >= SPAN_S && n >= MIN_SAMPLES {
            break;
        }
    }
    let mean = |v: &[f64; 3]| v.map(|x| x / n as f64);
    let (g_tgp, g_fp, a_fp) = (mean(&sum[0]), mean(&sum[1]), mean(&sum[2]));
    // Still: slow on average, and not shaking.
    for (m, q) in [(&g_tgp, &sq[0]), (&g_fp, &sq[1])] {
        let norm = m.iter().map(|x| x * x).sum::<f64>().sqrt();
        let spread = (0..3)
            .map(|k| (q[k] / n as f64 - m[k] * m[k]).max(0.0))
            .sum::<f64>()
            .sqrt();
        if !(norm < STILL_RATE && spread < 2.0 * STILL_RATE) {
            return Err("motion detected".into());
        }
    }
    let a = nalgebra::Vector3::new(a_fp[0], a_fp[1], a_fp[2]);
    let off_gravity = (a.norm() - 9.80665).abs();
    if off_gravity.is_nan() || off_gravity >= STILL_ACCEL {
        return Err("motion detected".into());
    }
    let writes: Vec<(&str, f64)> = match kind {
        Kind::Gyro => ["X", "Y", "Z"]
            .iter()
            .enumerate()
            .flat_map(|(k, ax)| [(gyro_param(0, ax), g_tgp[k]), (gyro_param(1, ax), g_fp[k])])
            .collect(),
        _ => {
            // Standing level, the specific force is straight up: its tilt in the IMU frame is
            // the IMU's mounting tilt (FRD: −g on z when level).
            let roll = (-a[1]).atan2(-a[2]);
            let pitch = a[0].atan2(a[1].hypot(a[2]));
            vec![
                ("SENS_BOARD_X_OFF", roll.to_degrees()),
                ("SENS_BOARD_Y_OFF", pitch.to_degrees()),
            ]
        }
    };
    for (name, value) in writes {
        if let Err(e) = shared.set_param(name, value).await {
            return Err(format!("{name} = {value}: {e:?}"));
        }
    }
    Ok(())
}

fn gyro_param(part: usize, axis: &str) -> &'static str {
    match (part, axis) {
        (0, "X") => "CAL_GYRO0_XOFF",
        (0, "Y") => "CAL_GYRO0_YOFF",
        (0, _) => "CAL_GYRO0_ZOFF",
        (_, "X") => "CAL_GYRO1_XOFF",
        (_, "Y") => "CAL_GYRO1_YOFF",
        _ => "CAL_GYRO1_ZOFF",
    }
}
