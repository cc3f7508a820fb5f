//! The rig: the simulator stepping in real time with the five emulated devices on its sensors and
//! actuators — the VN-100s carry the simulated IMUs (and the fuselage unit the barometer and
//! magnetometer), the u-blox the GNSS, the DYNAMIXEL bus reads the simulated shaft angles and
//! drives the simulated servos, the Maestro's pulses drive the simulated rotors. A flight stack on
//! the serial backend flies the simulated vehicle through its real drivers.
//!
//! The rig also measures the serial path: for every motor command the Maestro receives, the time
//! since the newest TGP IMU packet written before it. With one IMU sample per tick that is the
//! sample the command answers, as long as the path is shorter than the sample period.
//!
//! A little over ~600 lines: a test-support crate's one rig (or its five devices), kept whole so a
//! bench setup reads it top to bottom.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use t3_config::daemon::{
    CrsfSettings, DxlMode, DxlSettings, MaestroSettings, RcProtocol, SerialSettings, ServoProtocol,
    UbxSettings, VescSettings, VnSettings,
};
use t3_hal::geo::{GeoPoint, LocalFrame};
use t3_hal::serial::{crsf, dxl, nmea, sbus, sts, ubx, vn};
use t3_sim::linkage::Pair;
use t3_sim::servo::ServoCommand;
use t3_sim::world::{Input, World, WorldParams};

use crate::devices::{Crsf, DxlBus, Maestro, ServoDemand, StsBus, Ublox, VescBus, Vn};
use crate::port::{Port, lock};

/// The rig's devices.
pub struct Devices {
    /// TGP VN-100.
    pub imu_tgp: Port<Vn>,
    /// FP VN-100 (with mag and pressure).
    pub imu_fp: Port<Vn>,
    /// DYNAMIXEL bus.
    pub servos: Port<DxlBus>,
    /// Feetech STS bus, when the rig's servos are Feetech (then the settings point here).
    pub servos_sts: Option<Port<StsBus>>,
    /// Maestro.
    pub motors: Port<Maestro>,
    /// VESCs, when the rig's ESCs are VESCs (then the settings point here).
    pub vesc: Option<Port<VescBus>>,
    /// u-blox.
    pub gnss: Port<Ublox>,
    /// CRSF receiver.
    pub rc: Port<Crsf>,
}

/// What the rig measured.
#[derive(Debug, Clone, Default)]
pub struct RigStats {
    /// Physics steps taken.
    pub steps: u64,
    /// Steps more than 5 ms behind the wall clock.
    pub late_steps: u64,
    /// Serial-path latencies: TGP IMU packet written → motor command received, s.
    pub latencies: Vec<f64>,
    /// Highest FP altitude above the start, m.
    pub max_height: f64,
    /// Motor commands received.
    pub motor_commands: u64,
}

impl RigStats {
    /// A percentile (0–100) of the latencies, s.
    pub fn latency_percentile(&self, p: f64) -> Option<f64> {
        let mut v = self.latencies.clone();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let i = ((p / 100.0) * (v.len() - 1) as f64).round() as usize;
        v.get(i.min(v.len() - 1)).copied()
    }
}

/// The simulated vehicle behind its emulated devices.
pub struct Rig {
    /// The devices (to inject faults, unplug, read state).
    pub devices: Arc<Devices>,
    settings: SerialSettings,
    stats: Arc<Mutex<RigStats>>,
    truth: Arc<Mutex<Option<t3_sim::truth::Truth>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// How the rig is set up.
#[derive(Debug, Clone)]
pub struct RigConfig {
    /// The vehicle.
    pub vehicle: t3_config::Vehicle,
    /// Where it starts.
    pub home: GeoPoint,
    /// Noise seed.
    pub seed: u64,
    /// Where the ports' links go (one per device: `imu_tgp`, `servos`, …).
    pub dir: PathBuf,
    /// The receiver speaks NMEA only (no UBX): the driver's fallback.
    pub gnss_nmea: bool,
    /// The RC receiver speaks SBUS instead of CRSF.
    pub rc_sbus: bool,
    /// The servos are Feetech STS (position only) instead of DYNAMIXEL.
    pub servos_feetech: bool,
    /// The ESCs are VESCs (one on the UART, three over CAN) instead of the Maestro's.
    pub motors_vesc: bool,
}

impl RigConfig {
    /// The default devices for `vehicle` at `home`, links under `dir`.
    pub fn new(vehicle: t3_config::Vehicle, home: GeoPoint, seed: u64, dir: PathBuf) -> Self {
        Self {
            vehicle,
            home,
            seed,
            dir,
            gnss_nmea: false,
            rc_sbus: false,
            servos_feetech: false,
            motors_vesc: false,
        }
    }
}

fn err(e: std::io::Error) -> String {
    e.to_string()
}

impl Rig {
    /// Creates the devices and starts the world in real time.
    pub fn start(cfg: RigConfig) -> Result<Self, String> {
        std::fs::create_dir_all(&cfg.dir).map_err(err)?;
        let link = |name: &str| cfg.dir.join(name);
        let settings = SerialSettings {
            imu_tgp: VnSettings {
                port: path_str(&link("imu_tgp")),
                baud: 921_600,
                divisor: 1,
                orientation_deg: [0.0; 3],
                mag_pressure: false,
            },
            imu_fp: Some(VnSettings {
                port: path_str(&link("imu_fp")),
                baud: 921_600,
                divisor: 1,
                orientation_deg: [0.0; 3],
                mag_pressure: true,
            }),
            servos: Some(DxlSettings {
                port: path_str(&link(if cfg.servos_feetech {
                    "servos_sts"
                } else {
                    "servos"
                })),
                protocol: if cfg.servos_feetech {
                    ServoProtocol::Feetech
                } else {
                    ServoProtocol::Dynamixel
                },
                baud: 1_000_000,
                ids: [1, 2],
                mode: if cfg.servos_feetech {
                    DxlMode::Position
                } else {
                    DxlMode::Current
                },
                watchdog_ms: 100,
                torque_per_unit: 0.00479,
                reply_timeout_ms: 5,
            }),
            vesc: cfg.motors_vesc.then(|| VescSettings {
                port: path_str(&link("vesc")),
                baud: 115_200,
                local: 0,
                can_ids: [1, 2, 3, 4],
                max_erpm: 40_000.0,
            }),
            motors: (!cfg.motors_vesc).then_some(MaestroSettings {
                port: path_str(&link("motors")),
                baud: 115_200,
                channels: [0, 1, 2, 3],
                min_us: 1000.0,
                max_us: 2000.0,
                disarmed_us: 1000.0,
                battery_channel: Some(11),
                battery_volts_per_count: 5.0 / 1023.0 * 11.0,
            }),
            gnss: Some(UbxSettings {
                port: path_str(&link("gnss")),
                baud: 115_200,
                initial_baud: None,
                rate_hz: 5.0,
            }),
            rc: Some(CrsfSettings {
                port: path_str(&link("rc")),
                baud: None,
                protocol: if cfg.rc_sbus {
                    RcProtocol::Sbus
                } else {
                    RcProtocol::Crsf
                },
                sticks: true,
                channel_map: [1, 2, 3, 4],
                reversed: [false; 4],
            }),
            imu_samples_per_tick: 2,
            probe_timeout_ms: 3000,
        };
        let servo_ids = settings.servos.as_ref().map_or([1, 2], |s| s.ids);
        let devices = Arc::new(Devices {
            imu_tgp: Port::new(&link("imu_tgp"), Vn::default()).map_err(err)?,
            imu_fp: Port::new(&link("imu_fp"), Vn::default()).map_err(err)?,
            servos: Port::new(&link("servos"), DxlBus::new(servo_ids)).map_err(err)?,
            vesc: if cfg.motors_vesc {
                Some(Port::new(&link("vesc"), VescBus::new(0, [1, 2, 3, 4])).map_err(err)?)
            } else {
                None
            },
            servos_sts: if cfg.servos_feetech {
                Some(Port::new(&link("servos_sts"), StsBus::new(servo_ids)).map_err(err)?)
            } else {
                None
            },
            motors: Port::new(
                &link("motors"),
                Maestro::new(0.1, 4000), // home 1000 µs: the ESCs stop
            )
            .map_err(err)?,
            gnss: Port::new(&link("gnss"), Ublox::new(cfg.gnss_nmea)).map_err(err)?,
            rc: Port::new(&link("rc"), Crsf).map_err(err)?,
        });
        let world = World::new(
            &cfg.vehicle,
            WorldParams {
                seed: cfg.seed,
                ..WorldParams::default()
            },
        )
        .map_err(|e| e.to_string())?;
        let stats = Arc::new(Mutex::new(RigStats::default()));
        let truth = Arc::new(Mutex::new(None));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (devices, stats, truth, stop) =
                (devices.clone(), stats.clone(), truth.clone(), stop.clone());
            let s = settings.clone();
            let frame = LocalFrame::new(cfg.home);
            let vehicle = cfg.vehicle.clone();
            std::thread::Builder::new()
                .name("rig".into())
                .spawn(move || {
                    // The vehicle's physics and its devices' clocks: real time, whatever else
                    // the machine does (best effort).
                    let _ = t3_hal::realtime::fifo(crate::DEVICE_PRIORITY);
                    run(world, &vehicle, frame, &s, &devices, &stats, &truth, &stop)
                })
                .map_err(err)?
        };
        Ok(Self {
            devices,
            settings,
            stats,
            truth,
            stop,
            thread: Some(thread),
        })
    }

    /// The serial settings that reach these devices (ports are the rig's links).
    pub fn settings(&self) -> &SerialSettings {
        &self.settings
    }

    /// The `[hal]` section of a `t3d --config` file that flies this rig.
    pub fn toml(&self) -> String {
        let s = &self.settings;
        let mut t = String::from("[hal]\nbackend = \"serial\"\n\n[hal.serial]\n");
        t += &format!(
            "imu_samples_per_tick = {}\nprobe_timeout_ms = {}\n\n",
            s.imu_samples_per_tick, s.probe_timeout_ms
        );
        let vn = |name: &str, v: &VnSettings| {
            format!(
                "[hal.serial.{name}]\nport = {:?}\nbaud = {}\ndivisor = {}\nmag_pressure = {}\n\n",
                v.port, v.baud, v.divisor, v.mag_pressure
            )
        };
        t += &vn("imu_tgp", &s.imu_tgp);
        if let Some(v) = &s.imu_fp {
            t += &vn("imu_fp", v);
        }
        if let Some(d) = &s.servos {
            t += &format!(
                "[hal.serial.servos]\nport = {:?}\nbaud = {}\nids = [{}, {}]\nwatchdog_ms = {}\nprotocol = \"{}\"\nmode = \"{}\"\n\n",
                d.port,
                d.baud,
                d.ids[0],
                d.ids[1],
                d.watchdog_ms,
                match d.protocol {
                    ServoProtocol::Dynamixel => "dynamixel",
                    ServoProtocol::Feetech => "feetech",
                },
                match d.mode {
                    DxlMode::Current => "current",
                    DxlMode::Position => "position",
                }
            );
        }
        if let Some(m) = &s.motors {
            t += &format!(
                "[hal.serial.motors]\nport = {:?}\nchannels = {:?}\nmin_us = {:?}\nmax_us = {:?}\n",
                m.port, m.channels, m.min_us, m.max_us
            );
            if let Some(b) = m.battery_channel {
                t += &format!("battery_channel = {b}\n");
            }
            t += "\n";
        }
        if let Some(g) = &s.gnss {
            t += &format!(
                "[hal.serial.gnss]\nport = {:?}\nbaud = {}\nrate_hz = {:?}\n\n",
                g.port, g.baud, g.rate_hz
            );
        }
        if let Some(r) = &s.rc {
            t += &format!(
                "[hal.serial.rc]\nport = {:?}\nprotocol = \"{}\"\n",
                r.port,
                match r.protocol {
                    RcProtocol::Crsf => "crsf",
                    RcProtocol::Sbus => "sbus",
                }
            );
        }
        t
    }

    /// What the rig measured so far.
    pub fn stats(&self) -> RigStats {
        lock(&self.stats).clone()
    }

    /// The simulator's truth after the last step.
    pub fn truth(&self) -> Option<t3_sim::truth::Truth> {
        *lock(&self.truth)
    }

    /// Stops the world.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        self.stop();
    }
}

fn path_str(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn f3(v: &t3_sim::math::Vec3) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

#[allow(clippy::too_many_arguments)]
#[allow(clippy::disallowed_methods)] // the rig paces the world on the wall clock: real hardware time
fn run(
    mut world: World,
    vehicle: &t3_config::Vehicle,
    frame: LocalFrame,
    s: &SerialSettings,
    d: &Devices,
    stats: &Mutex<RigStats>,
    truth: &Mutex<Option<t3_sim::truth::Truth>>,
    stop: &AtomicBool,
) {
    let start = Instant::now();
    let r = &vehicle.rotors;
    let esc = s.motors.clone();
    let torque_unit = s.servos.as_ref().map_or(0.00479, |x| x.torque_per_unit);
    let mut imu_writes: std::collections::VecDeque<Instant> = std::collections::VecDeque::new();
    let mut seen_commands = 0u64;
    let z0 = world.truth().fp.position_ned[2];
    let (mut baro, mut mag) = (None, None);
    let mut rc_due = 0.0;
    let sbus_rc =
        s.rc.as_ref()
            .is_some_and(|r| r.protocol == RcProtocol::Sbus);
    while !stop.load(Ordering::Relaxed) {
        let t = world.time();
        // The commands the devices hold now.
        let maestro = {
            let mut m = lock(d.motors.shared());
            m.t = t;
            m.device.check_timeout(t);
            (
                m.device.targets,
                m.device.commands,
                m.device.last_command_at,
            )
        };
        if maestro.1 > seen_commands {
            seen_commands = maestro.1;
            // The command answers the newest IMU packet written before it arrived.
            if let Some(at) = maestro.2
                && let Some(w) = imu_writes.iter().rev().find(|w| **w <= at)
            {
                let mut st = lock(stats);
                st.latencies.push((at - *w).as_secs_f64());
                st.motor_commands = seen_commands;
            }
        }
        let vesc_thrust = s.vesc.as_ref().zip(d.vesc.as_ref()).map(|(v, p)| {
            let mut b = lock(p.shared());
            b.t = t;
            b.device.erpm.map(|e| {
                if e <= 0 {
                    0.0
                } else {
                    let u = (f64::from(e) / v.max_erpm).powi(2).clamp(0.0, 1.0);
                    r.min_thrust + u * (r.max_thrust - r.min_thrust)
                }
            })
        });
        let thrust = vesc_thrust.unwrap_or_else(|| {
            esc.as_ref().map_or([0.0; 4], |e| {
                e.channels.map(|ch| {
                    let us = f64::from(maestro.0[usize::from(ch)]) / 4.0;
                    if us <= e.min_us + 5.0 {
                        0.0 // an ESC below its range does not spin
                    } else {
                        let u = ((us - e.min_us) / (e.max_us - e.min_us)).clamp(0.0, 1.0);
                        r.min_thrust + u * (r.max_thrust - r.min_thrust)
                    }
                })
            })
        });
        let servo = {
            let demand = match &d.servos_sts {
                Some(p) => {
                    let mut b = lock(p.shared());
                    b.t = t;
                    b.device.demand()
                }
                None => {
                    let mut b = lock(d.servos.shared());
                    b.t = t;
                    b.device.check_watchdog(t);
                    b.device.demand()
                }
            };
            match demand {
                ServoDemand::Off => ServoCommand::Off,
                ServoDemand::Angle(a) => ServoCommand::ShaftAngle(Pair::new(a[0], a[1])),
                ServoDemand::Current(c) => ServoCommand::ShaftTorque(Pair::new(
                    f64::from(c[0]) * torque_unit,
                    f64::from(c[1]) * torque_unit,
                )),
            }
        };
        let out = match world.step(&Input { thrust, servo }) {
            Ok(o) => *o,
            Err(_) => break, // the vehicle crashed out of the model: the rig stops
        };
        let tr = *world.truth();
        // Encoders: the true shaft angles.
        {
            let mut b = lock(d.servos.shared());
            for (i, sv) in b.device.servos.iter_mut().enumerate() {
                sv.present_position = dxl::angle_to_steps(tr.servo.shaft_angle[i]);
            }
        }
        if let Some(p) = &d.servos_sts {
            let mut b = lock(p.shared());
            for i in 0..2 {
                b.device.present[i] = sts::angle_to_steps(tr.servo.shaft_angle[i]);
            }
        }
        if let Some(p) = &d.vesc {
            let mut b = lock(p.shared());
            b.device.v_in = tr.battery.voltage;
            b.device.current_in = tr.battery.current;
        }
        {
            let mut m = lock(d.motors.shared());
            if let Some(ch) = s.motors.as_ref().and_then(|e| e.battery_channel)
                && let Some(e) = s.motors.as_ref()
            {
                let counts = tr.battery.voltage / e.battery_volts_per_count;
                m.device.inputs[usize::from(ch)] = counts.round().clamp(0.0, 1023.0) as u16;
            }
        }
        if let Some(b) = out.baro {
            baro = Some(b);
        }
        if let Some(m) = out.mag {
            mag = Some(m);
        }
        let time_ns = (world.time() * 1e9).round() as u64;
        if let Some(imu) = out.imu_tgp {
            let mut v = lock(d.imu_tgp.shared());
            v.t = t;
            let sample = vn::Output {
                time_startup_ns: Some(time_ns),
                quaternion: Some([0.0, 0.0, 0.0, 1.0]),
                angular_rate: Some(f3(&imu.gyro_frd)),
                accel: Some(f3(&imu.accel_frd)),
                ..vn::Output::default()
            };
            if let Some(p) = v.device.packet(&sample) {
                v.send(&p);
                if imu_writes.len() == 16 {
                    imu_writes.pop_front();
                }
                imu_writes.push_back(Instant::now());
            }
        }
        if let Some(imu) = out.imu_fp {
            let mut v = lock(d.imu_fp.shared());
            v.t = t;
            let sample = vn::Output {
                time_startup_ns: Some(time_ns),
                quaternion: Some([0.0, 0.0, 0.0, 1.0]),
                angular_rate: Some(f3(&imu.gyro_frd)),
                accel: Some(f3(&imu.accel_frd)),
                mag_gauss: mag.map(|m| f3(&m.field_frd)),
                temperature_c: baro.map(|b| b.temperature_c as f32),
                pressure_kpa: baro.map(|b| (b.pressure_pa / 1000.0) as f32),
                ..vn::Output::default()
            };
            if let Some(p) = v.device.packet(&sample) {
                v.send(&p);
            }
        }
        if let Some(g) = out.gps {
            let mut u = lock(d.gnss.shared());
            u.t = t;
            if u.device.nmea_only {
                let p = frame.to_geo(&[g.position_ned[0], g.position_ned[1], g.position_ned[2]]);
                let v = g.velocity_ned;
                for s in nmea_fix(t, &p, v[0], v[1]) {
                    u.send(s.as_bytes());
                }
            } else if u.device.nav_pvt {
                let p = frame.to_geo(&[g.position_ned[0], g.position_ned[1], g.position_ned[2]]);
                let mm = |x: f64| (x * 1000.0).round() as i32;
                let pvt = ubx::NavPvt {
                    itow_ms: (t * 1000.0) as u32,
                    fix_type: 3,
                    flags: 0x01 | (2 << 6), // fix OK, RTK fixed
                    num_sv: 18,
                    lon: (p.lon_deg * 1e7).round() as i32,
                    lat: (p.lat_deg * 1e7).round() as i32,
                    height_mm: mm(p.alt_m + 48.0),
                    hmsl_mm: mm(p.alt_m),
                    h_acc_mm: (g.h_acc * 1000.0) as u32,
                    v_acc_mm: (g.v_acc * 1000.0) as u32,
                    vel_ned_mm_s: [
                        mm(g.velocity_ned[0]),
                        mm(g.velocity_ned[1]),
                        mm(g.velocity_ned[2]),
                    ],
                    s_acc_mm_s: (g.s_acc * 1000.0) as u32,
                    pdop: 90,
                    ..ubx::NavPvt::default()
                };
                u.send(&ubx::frame(ubx::NAV_PVT.0, ubx::NAV_PVT.1, &pvt.payload()));
            }
        }
        if t >= rc_due {
            rc_due = t + 0.02; // 50 Hz, sticks centred, full link quality
            let mut c = lock(d.rc.shared());
            c.t = t;
            if sbus_rc {
                c.send(&sbus::encode(&sbus::Frame {
                    channels: [992; 16],
                    frame_lost: false,
                    failsafe: false,
                }));
            } else {
                c.send(&crsf::link_frame(&crsf::LinkStatistics {
                    uplink_link_quality: 100,
                    ..crsf::LinkStatistics::default()
                }));
                c.send(&crsf::channels_frame(&[992; 16]));
            }
        }
        {
            let mut st = lock(stats);
            st.steps += 1;
            st.max_height = st.max_height.max(z0 - tr.fp.position_ned[2]);
        }
        *lock(truth) = Some(tr);
        // Real time.
        let due = start + Duration::from_secs_f64(world.time());
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        } else if now - due > Duration::from_millis(5) {
            lock(stats).late_steps += 1;
        }
    }
}

/// GGA and RMC sentences of a fix at `p` moving `vn`, `ve` m/s.
fn nmea_fix(t: f64, p: &GeoPoint, vn: f64, ve: f64) -> [String; 2] {
    let dm = |deg: f64, width: usize| {
        let a = deg.abs();
        let d = a.floor();
        format!("{:0width$}{:08.5}", d as u32, (a - d) * 60.0, width = width)
    };
    let (ns, ew) = (
        if p.lat_deg >= 0.0 { "N" } else { "S" },
        if p.lon_deg >= 0.0 { "E" } else { "W" },
    );
    let secs = t.rem_euclid(86_400.0);
    let hms = format!(
        "{:02}{:02}{:05.2}",
        (secs / 3600.0) as u32,
        ((secs % 3600.0) / 60.0) as u32,
        secs % 60.0
    );
    let gga = format!(
        "GPGGA,{hms},{},{ns},{},{ew},1,12,0.8,{:.1},M,48.0,M,,",
        dm(p.lat_deg, 2),
        dm(p.lon_deg, 3),
        p.alt_m
    );
    let speed_kn = vn.hypot(ve) / 0.514_444;
    let course = ve.atan2(vn).to_degrees().rem_euclid(360.0);
    let rmc = format!(
        "GPRMC,{hms},A,{},{ns},{},{ew},{speed_kn:.3},{course:.2},131226,,,A",
        dm(p.lat_deg, 2),
        dm(p.lon_deg, 3)
    );
    [gga, rmc].map(|b| format!("${b}*{:02X}\r\n", nmea::checksum(&b)))
}
