//! The `QGC WPL 110` text format (MAVProxy's and Mission Planner's waypoint files), read and
//! written.

use super::*;

impl Plan {
    /// Parses a `QGC WPL 110` file: line 0 after the header is home, the rest the mission.
    pub fn from_wpl(text: &str, file: impl AsRef<Path>) -> Result<Self, PlanError> {
        let file = file.as_ref();
        let err = |line: usize, reason: String| PlanError::Line {
            file: file.to_owned(),
            line,
            reason,
        };
        let mut lines = text.lines().enumerate();
        match lines.next() {
            Some((_, h)) if h.trim() == "QGC WPL 110" => {}
            Some((_, h)) => {
                return Err(err(
                    1,
                    format!("`{}`: expected the header `QGC WPL 110`", h.trim()),
                ));
            }
            None => return Err(err(1, "empty file".into())),
        }
        let mut plan = Plan::default();
        let mut expect = 0usize;
        for (n, line) in lines {
            let line_no = n + 1;
            let t = line.trim();
            if t.is_empty() {
                continue;
            }
            let f: Vec<&str> = t.split_whitespace().collect();
            if f.len() != 12 {
                return Err(err(line_no, format!("{} fields, expected 12", f.len())));
            }
            let int = |i: usize, what: &str| -> Result<i64, PlanError> {
                f[i].parse::<i64>()
                    .map_err(|_| err(line_no, format!("{what} `{}` is not an integer", f[i])))
            };
            let real = |i: usize, what: &str| -> Result<f64, PlanError> {
                f[i].parse::<f64>()
                    .map_err(|_| err(line_no, format!("{what} `{}` is not a number", f[i])))
            };
            let seq = int(0, "index")?;
            if seq != expect as i64 {
                return Err(err(line_no, format!("index {seq}, expected {expect}")));
            }
            expect += 1;
            let fr = int(2, "frame")?;
            let command = int(3, "command")?;
            if !(0..=255).contains(&fr) || !(0..=65535).contains(&command) {
                return Err(err(line_no, "frame or command out of range".into()));
            }
            let (fr, command) = (fr as u8, command as u16);
            let p = [
                real(4, "param 1")? as f32,
                real(5, "param 2")? as f32,
                real(6, "param 3")? as f32,
                real(7, "param 4")? as f32,
            ];
            let (x, y, z) = (real(8, "x")?, real(9, "y")?, real(10, "z")?);
            let autocontinue = int(11, "autocontinue")? != 0;
            if seq == 0 {
                plan.home = Some(GeoPoint {
                    lat_deg: x,
                    lon_deg: y,
                    alt_m: z,
                });
                continue;
            }
            let mut it = MissionItem::from_float_xy(command, fr, p, x, y, z as f32);
            it.autocontinue = autocontinue;
            if command == cmd::DO_JUMP {
                // Indices in the file count the home line; the vehicle's do not.
                it.params[0] -= 1.0;
            }
            plan.mission.push(it);
        }
        plan.validated(file)
    }

    /// Writes `QGC WPL 110` (home first: the planned home, or the origin when there is none).
    pub fn to_wpl(&self) -> String {
        let mut out = String::from("QGC WPL 110\n");
        let h = self.home.unwrap_or(GeoPoint {
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_m: 0.0,
        });
        out.push_str(&format!(
            "0\t1\t0\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t{:.3}\t1\n",
            h.lat_deg, h.lon_deg, h.alt_m
        ));
        for (i, it) in self.mission.iter().enumerate() {
            // As many decimals as the integer form holds: 7 (degrees), 4 (metres), none.
            let (x, y) = it.float_xy();
            let places = if frame::is_global(it.frame) {
                8
            } else if it.frame == frame::LOCAL_NED {
                4
            } else {
                0
            };
            let (x, y) = (format!("{x:.places$}"), format!("{y:.places$}"));
            let mut p = it.params;
            if it.command == cmd::DO_JUMP {
                p[0] += 1.0;
            }
            let f = |v: f32| {
                if v.is_finite() {
                    format!("{v}")
                } else {
                    "nan".to_owned()
                }
            };
            out.push_str(&format!(
                "{}\t0\t{}\t{}\t{}\t{}\t{}\t{}\t{x}\t{y}\t{}\t{}\n",
                i + 1,
                it.frame,
                it.command,
                f(p[0]),
                f(p[1]),
                f(p[2]),
                f(p[3]),
                f(it.z),
                u8::from(it.autocontinue)
            ));
        }
        out
    }
}
