//! A console for the companion computer and ground stations over SERIAL_CONTROL (the shell
//! device, as PX4's `nsh` over MAVLink: MAVSDK's Shell plugin, QGroundControl's MAVLink
//! console, PX4's `mavlink_shell.py`). A small, safe set of commands that look at the daemon and
//! set its parameters — nothing that runs anything outside it:
//!
//! `help`, `ver`, `status`, `param show [NAME|PREFIX*]`, `param set NAME VALUE`, `log list`,
//! `failsafe status`, `sensors`.
//!
//! Input arrives in chunks of up to 70 bytes; each line (up to `\n`) is one command. The output
//! goes back to the sender as SERIAL_CONTROL replies of up to 70 bytes, then the prompt.

use std::fmt::Write as _;

use super::*;

/// The prompt after each command's output.
const PROMPT: &str = "t3d> ";
/// The longest line kept, bytes (a longer one is refused whole).
const MAX_LINE: usize = 512;
/// SERIAL_CONTROL's data field, bytes.
const CHUNK: usize = 70;

/// Input not yet ended by a newline, per sender.
#[derive(Debug, Default)]
pub(super) struct ShellInput {
    pending: Vec<(SocketAddr, Vec<u8>)>,
}

/// A SERIAL_CONTROL message for the shell.
pub(super) async fn handle(
    link: &Link,
    shared: &Shared,
    m: &mav::SERIAL_CONTROL_DATA,
    from: SocketAddr,
) {
    if m.device != mav::SerialControlDev::SERIAL_CONTROL_DEV_SHELL {
        return;
    }
    let n = usize::from(m.count).min(m.data.len());
    let lines = {
        let mut input = shared.shell.lock().unwrap_or_else(|e| e.into_inner());
        let slot = match input.pending.iter().position(|(a, _)| *a == from) {
            Some(i) => i,
            None => {
                // Keep a few senders' partial lines only.
                if input.pending.len() >= 8 {
                    input.pending.remove(0);
                }
                input.pending.push((from, Vec::new()));
                input.pending.len() - 1
            }
        };
        let buf = &mut input.pending[slot].1;
        buf.extend_from_slice(&m.data[..n]);
        let mut lines = Vec::new();
        while let Some(end) = buf.iter().position(|b| *b == b'\n' || *b == b'\r') {
            let line: Vec<u8> = buf.drain(..=end).collect();
            lines.push(line);
        }
        if buf.len() > MAX_LINE {
            buf.clear();
            lines.push(b"\x00too long".to_vec());
        }
        lines
    };
    for line in lines {
        let text = String::from_utf8_lossy(&line);
        let command = text.trim_matches(|c: char| c.is_whitespace() || c == '\0');
        let out = if text.starts_with('\0') {
            format!("line longer than {MAX_LINE} bytes: refused\n")
        } else if command.is_empty() {
            String::new()
        } else {
            run(shared, command).await
        };
        reply(link, &(out + PROMPT), from).await;
    }
}

/// Sends `text` to `to` in SERIAL_CONTROL replies.
async fn reply(link: &Link, text: &str, to: SocketAddr) {
    for chunk in text.as_bytes().chunks(CHUNK) {
        let mut data = [0u8; CHUNK];
        data[..chunk.len()].copy_from_slice(chunk);
        let m = MavMessage::SERIAL_CONTROL(mav::SERIAL_CONTROL_DATA {
            baudrate: 0,
            timeout: 0,
            device: mav::SerialControlDev::SERIAL_CONTROL_DEV_SHELL,
            flags: mav::SerialControlFlag::SERIAL_CONTROL_FLAG_REPLY,
            count: chunk.len() as u8,
            data,
            ..mav::SERIAL_CONTROL_DATA::DEFAULT
        });
        link.send_to(&m, to).await;
    }
}

/// Runs one command line and returns its output.
async fn run(shared: &Shared, line: &str) -> String {
    let words: Vec<&str> = line.split_whitespace().collect();
    let s = shared.snap();
    let mut out = String::new();
    match words.as_slice() {
        ["help"] | ["?"] => {
            out.push_str(
                "commands:\n  help              this list\n  ver               the daemon's version\n  status            armed, mode, position, battery\n  param show [NAME|PREFIX*]\n  param set NAME VALUE\n  log list          the flight logs\n  failsafe status   active faults and the action\n  sensors           each sensor's health\n",
            );
        }
        ["ver"] | ["ver", "all"] => {
            let _ = writeln!(
                out,
                "t3d {} (T3-multirotor flight stack), MAVLink 2, {} identity",
                env!("CARGO_PKG_VERSION"),
                match shared.identity {
                    t3_config::daemon::Identity::Px4 => "PX4",
                    t3_config::daemon::Identity::Generic => "generic",
                }
            );
        }
        ["status"] => {
            let _ = writeln!(
                out,
                "{}, {} ({:?}), {:.1} s since start",
                if s.armed { "armed" } else { "disarmed" },
                s.mode.name(),
                s.phase,
                s.t
            );
            let p = s.estimate.position;
            let _ = writeln!(
                out,
                "position {:.2} N {:.2} E {:.2} D m (local), estimate {}",
                p[0],
                p[1],
                p[2],
                if s.estimate.healthy {
                    "healthy"
                } else {
                    "not healthy"
                }
            );
            let _ = writeln!(
                out,
                "battery {:.2} V {:.2} A, {:.0} % left",
                s.battery_v,
                s.battery_a,
                s.battery_remaining * 100.0
            );
        }
        ["param", "show"] | ["param", "show", _] => {
            let want = words.get(2).copied();
            let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
            let mut shown = 0;
            for i in 0..store.len() {
                let Some((name, value)) = store.get(i) else {
                    continue;
                };
                let hit = match want {
                    None => true,
                    Some(w) => match w.strip_suffix('*') {
                        Some(prefix) => name.starts_with(&prefix.to_ascii_uppercase()),
                        None => name.eq_ignore_ascii_case(w),
                    },
                };
                if hit {
                    shown += 1;
                    let _ = if value.is_int() {
                        writeln!(out, "{name} = {}", value.as_f64() as i64)
                    } else {
                        writeln!(out, "{name} = {}", value.as_f64() as f32)
                    };
                }
            }
            if shown == 0 {
                let _ = writeln!(out, "no parameter {}", want.unwrap_or(""));
            }
        }
        ["param", "set", name, value] => out = param_set(shared, name, value).await,
        ["log", "list"] => match &shared.log_dir {
            None => out.push_str("no log directory\n"),
            Some(dir) => {
                let mut logs: Vec<(String, u64)> = std::fs::read_dir(dir)
                    .into_iter()
                    .flatten()
                    .filter_map(Result::ok)
                    .filter(|e| e.path().extension().is_some_and(|x| x == "ulg"))
                    .map(|e| {
                        let size = e.metadata().map_or(0, |m| m.len());
                        (e.file_name().to_string_lossy().into_owned(), size)
                    })
                    .collect();
                logs.sort();
                for (name, size) in &logs {
                    let _ = writeln!(out, "{name}  {:.1} kB", *size as f64 / 1e3);
                }
                let _ = writeln!(out, "{} log(s) in {}", logs.len(), dir.display());
            }
        },
        ["failsafe", "status"] => {
            let d = s.failsafe;
            let active: Vec<String> = d.active.iter().map(|f| format!("{f:?}")).collect();
            let _ = writeln!(
                out,
                "active: {}; action in force: {:?}",
                if active.is_empty() {
                    "none".to_owned()
                } else {
                    active.join(", ")
                },
                d.action
            );
            for text in s.events.since(s.events.count().saturating_sub(8)) {
                let _ = writeln!(out, "  {text}");
            }
        }
        ["sensors"] => {
            let h = &s.sensors;
            let ok = |b: bool| if b { "ok" } else { "missing" };
            let _ = writeln!(
                out,
                "imu (both) {}, magnetometer {}, barometer {}, gnss {}",
                ok(h.imu),
                ok(h.mag),
                ok(h.baro),
                ok(h.gnss)
            );
            if let Some(g) = s.gnss {
                let _ = writeln!(
                    out,
                    "gnss: {:?}, {} satellites, eph {:.2} m, epv {:.2} m",
                    g.fix, g.satellites, g.h_acc, g.v_acc
                );
            }
        }
        _ => {
            let _ = writeln!(out, "{}: command not found (try help)", words[0]);
        }
    }
    out
}

/// `param set NAME VALUE`: as a PARAM_SET of the parameter's own type.
async fn param_set(shared: &Shared, name: &str, value: &str) -> String {
    let name = name.to_ascii_uppercase();
    let Ok(v) = value.parse::<f64>() else {
        return format!("{value}: not a number\n");
    };
    match shared.set_param(&name, v).await {
        Ok((_, value)) => format!("{name} = {}\n", value.as_f64()),
        Err(ParamRefusal::DoesNotExist) => format!("no parameter {name}\n"),
        Err(ParamRefusal::OutOfRange) => format!("{name}: {v} is out of range\n"),
        Err(e) => format!("{name}: refused ({e:?})\n"),
    }
}
