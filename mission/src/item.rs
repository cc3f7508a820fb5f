//! Mission items with MISSION_ITEM_INT semantics, and their validation.
//!
//! Commands and frames are kept as their MAVLink numbers, so that plan files, the wire and the
//! executor share one representation without depending on a MAVLink crate.

use std::fmt;

/// The three lists a vehicle stores (MAVLink `MAV_MISSION_TYPE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MissionType {
    /// Navigation and action items.
    Mission,
    /// Geofence: polygons, circles.
    Fence,
    /// Rally (safe landing) points.
    Rally,
}

impl MissionType {
    /// The MAVLink number.
    pub fn number(self) -> u8 {
        match self {
            MissionType::Mission => 0,
            MissionType::Fence => 1,
            MissionType::Rally => 2,
        }
    }

    /// From the MAVLink number (255, "all", is not a list of its own).
    pub fn from_number(n: u8) -> Option<Self> {
        match n {
            0 => Some(MissionType::Mission),
            1 => Some(MissionType::Fence),
            2 => Some(MissionType::Rally),
            _ => None,
        }
    }

    /// Index into per-type tables.
    pub fn index(self) -> usize {
        usize::from(self.number())
    }

    /// All three.
    pub const ALL: [MissionType; 3] =
        [MissionType::Mission, MissionType::Fence, MissionType::Rally];
}

/// MAVLink `MAV_FRAME` numbers the vehicle accepts.
pub mod frame {
    /// Latitude, longitude, altitude above mean sea level (floats in MISSION_ITEM).
    pub const GLOBAL: u8 = 0;
    /// North-east-down from the local origin, m.
    pub const LOCAL_NED: u8 = 1;
    /// Not a position (DO_ and CONDITION_ items).
    pub const MISSION: u8 = 2;
    /// Latitude, longitude, altitude above home.
    pub const GLOBAL_RELATIVE_ALT: u8 = 3;
    /// As GLOBAL, integer degrees·1e7.
    pub const GLOBAL_INT: u8 = 5;
    /// As GLOBAL_RELATIVE_ALT, integer degrees·1e7.
    pub const GLOBAL_RELATIVE_ALT_INT: u8 = 6;

    /// A global frame (x, y are latitude and longitude).
    pub fn is_global(f: u8) -> bool {
        matches!(
            f,
            GLOBAL | GLOBAL_RELATIVE_ALT | GLOBAL_INT | GLOBAL_RELATIVE_ALT_INT
        )
    }

    /// A frame whose altitude is above home.
    pub fn is_relative(f: u8) -> bool {
        matches!(f, GLOBAL_RELATIVE_ALT | GLOBAL_RELATIVE_ALT_INT)
    }
}

/// MAVLink `MAV_CMD` numbers of the commands the vehicle stores and knows.
pub mod cmd {
    /// Fly to a position.
    pub const NAV_WAYPOINT: u16 = 16;
    /// Loiter indefinitely.
    pub const NAV_LOITER_UNLIM: u16 = 17;
    /// Loiter for a time.
    pub const NAV_LOITER_TIME: u16 = 19;
    /// Return to launch.
    pub const NAV_RETURN_TO_LAUNCH: u16 = 20;
    /// Land.
    pub const NAV_LAND: u16 = 21;
    /// Take off.
    pub const NAV_TAKEOFF: u16 = 22;
    /// Wait (a time or until a time of day).
    pub const NAV_DELAY: u16 = 93;
    /// Delay the next DO_ item.
    pub const CONDITION_DELAY: u16 = 112;
    /// Jump to an item, a number of times.
    pub const DO_JUMP: u16 = 177;
    /// Change the speed.
    pub const DO_CHANGE_SPEED: u16 = 178;
    /// Set home.
    pub const DO_SET_HOME: u16 = 179;
    /// Look at a location.
    pub const DO_SET_ROI_LOCATION: u16 = 195;
    /// Stop looking at a location.
    pub const DO_SET_ROI_NONE: u16 = 197;
    /// Point the mount (the fuselage).
    pub const DO_MOUNT_CONTROL: u16 = 205;
    /// Camera trigger distance.
    pub const DO_SET_CAM_TRIGG_DIST: u16 = 206;
    /// Point the gimbal (the fuselage).
    pub const DO_GIMBAL_MANAGER_PITCHYAW: u16 = 1000;
    /// Take or release gimbal control.
    pub const DO_GIMBAL_MANAGER_CONFIGURE: u16 = 1001;
    /// Start taking photos.
    pub const IMAGE_START_CAPTURE: u16 = 2000;
    /// Stop taking photos.
    pub const IMAGE_STOP_CAPTURE: u16 = 2001;
    /// Start video.
    pub const VIDEO_START_CAPTURE: u16 = 2500;
    /// Stop video.
    pub const VIDEO_STOP_CAPTURE: u16 = 2501;
    /// Fence polygon vertex, inclusion (param 1: vertex count).
    pub const FENCE_POLYGON_VERTEX_INCLUSION: u16 = 5001;
    /// Fence polygon vertex, exclusion (param 1: vertex count).
    pub const FENCE_POLYGON_VERTEX_EXCLUSION: u16 = 5002;
    /// Fence circle, inclusion (param 1: radius).
    pub const FENCE_CIRCLE_INCLUSION: u16 = 5003;
    /// Fence circle, exclusion (param 1: radius).
    pub const FENCE_CIRCLE_EXCLUSION: u16 = 5004;
    /// Rally point.
    pub const RALLY_POINT: u16 = 5100;

    /// A navigation command (one with a position or a time the vehicle flies).
    pub fn is_nav(c: u16) -> bool {
        matches!(
            c,
            NAV_WAYPOINT
                | NAV_LOITER_UNLIM
                | NAV_LOITER_TIME
                | NAV_RETURN_TO_LAUNCH
                | NAV_LAND
                | NAV_TAKEOFF
                | NAV_DELAY
        )
    }
}

/// One item, as MISSION_ITEM_INT carries it (the sequence number is its index in the list).
/// Equality is bit-for-bit (a NaN parameter equals the same NaN: "returned exactly as stored").
#[derive(Debug, Clone, Copy)]
pub struct MissionItem {
    /// `MAV_FRAME` number.
    pub frame: u8,
    /// `MAV_CMD` number.
    pub command: u16,
    /// The current item flag as uploaded.
    pub current: bool,
    /// Continue to the next item when done.
    pub autocontinue: bool,
    /// Parameters 1–4.
    pub params: [f32; 4],
    /// Latitude·1e7 (global frames) or x·1e4 m (local frames), or parameter 5.
    pub x: i32,
    /// Longitude·1e7 or y·1e4 m, or parameter 6.
    pub y: i32,
    /// Altitude, m (or z, or parameter 7).
    pub z: f32,
}

impl PartialEq for MissionItem {
    fn eq(&self, o: &Self) -> bool {
        self.frame == o.frame
            && self.command == o.command
            && self.current == o.current
            && self.autocontinue == o.autocontinue
            && self.params.map(f32::to_bits) == o.params.map(f32::to_bits)
            && self.x == o.x
            && self.y == o.y
            && self.z.to_bits() == o.z.to_bits()
    }
}

impl MissionItem {
    /// A waypoint at `lat`, `lon` (degrees), `alt` m above home.
    pub fn waypoint(lat: f64, lon: f64, alt: f32) -> Self {
        Self::from_float_xy(
            cmd::NAV_WAYPOINT,
            frame::GLOBAL_RELATIVE_ALT_INT,
            [0.0, 1.0, 0.0, f32::NAN],
            lat,
            lon,
            alt,
        )
    }

    /// The scale of the integer x and y: degrees·1e7 in global frames, metres·1e4 in LOCAL_NED,
    /// the value itself otherwise (parameters 5 and 6 of a DO_ item).
    fn xy_scale(f: u8) -> f64 {
        if frame::is_global(f) {
            1e7
        } else if f == frame::LOCAL_NED {
            1e4
        } else {
            1.0
        }
    }

    /// An item whose x and y are given as the floats MISSION_ITEM, `.plan` and `QGC WPL 110`
    /// carry (degrees, metres or the value), rounded to the integer form. A value that is not a
    /// number (or beyond the integer range) becomes `i32::MAX`, which no validation accepts as a
    /// position — never 0°N 0°E — except a NaN of NAV_LAND and NAV_TAKEOFF: 0 ("here").
    pub fn from_float_xy(
        command: u16,
        frame: u8,
        params: [f32; 4],
        x: f64,
        y: f64,
        z: f32,
    ) -> Self {
        let scale = Self::xy_scale(frame);
        let here = matches!(command, cmd::NAV_LAND | cmd::NAV_TAKEOFF);
        let int = |v: f64| {
            let scaled = (v * scale).round();
            if v.is_nan() && here {
                0
            } else if scaled.is_finite()
                && scaled >= f64::from(i32::MIN)
                && scaled < f64::from(i32::MAX)
            {
                scaled as i32
            } else {
                i32::MAX
            }
        };
        Self {
            frame,
            command,
            current: false,
            autocontinue: true,
            params,
            x: int(x),
            y: int(y),
            z,
        }
    }

    /// x and y as those floats: degrees, metres or the value.
    pub fn float_xy(&self) -> (f64, f64) {
        let scale = Self::xy_scale(self.frame);
        (f64::from(self.x) / scale, f64::from(self.y) / scale)
    }

    /// Latitude, degrees (global frames).
    pub fn lat(&self) -> f64 {
        f64::from(self.x) * 1e-7
    }

    /// Longitude, degrees (global frames).
    pub fn lon(&self) -> f64 {
        f64::from(self.y) * 1e-7
    }
}

/// The largest altitude (above or below the reference of the item's frame, m) an item may give:
/// beyond it the number is an error, never a height to fly to.
pub const ALTITUDE_LIMIT_M: f64 = 10_000.0;

/// A latitude/longitude pair that is a place on the Earth: finite, within ±90° and ±180°.
pub fn on_earth(lat: f64, lon: f64) -> bool {
    lat.is_finite() && lon.is_finite() && lat.abs() <= 90.0 && lon.abs() <= 180.0
}

/// Why an item or a list was refused; maps onto `MAV_MISSION_RESULT`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ItemError {
    /// A command the vehicle does not know, or not in this list type.
    #[error("item {seq}: command {command} is not supported in a {list} list")]
    UnsupportedCommand {
        /// Index.
        seq: u16,
        /// `MAV_CMD` number.
        command: u16,
        /// The list.
        list: &'static str,
    },
    /// A frame the command cannot use.
    #[error("item {seq}: frame {frame} is not supported for command {command}")]
    UnsupportedFrame {
        /// Index.
        seq: u16,
        /// `MAV_FRAME` number.
        frame: u8,
        /// `MAV_CMD` number.
        command: u16,
    },
    /// A latitude or longitude out of range.
    #[error("item {seq}: position out of range (lat {lat}, lon {lon})")]
    BadPosition {
        /// Index.
        seq: u16,
        /// Degrees.
        lat: f64,
        /// Degrees.
        lon: f64,
    },
    /// A parameter out of its range.
    #[error("item {seq}: parameter {param} = {value} is out of range")]
    BadParam {
        /// Index.
        seq: u16,
        /// 1–7.
        param: u8,
        /// The value.
        value: f64,
    },
    /// A DO_JUMP to an item that is not there.
    #[error("item {seq}: DO_JUMP to item {target}, but the mission has {count} items")]
    JumpToNowhere {
        /// Index.
        seq: u16,
        /// Target index.
        target: i64,
        /// List length.
        count: usize,
    },
    /// A fence polygon whose vertices disagree on their count.
    #[error("item {seq}: fence polygon vertex count {count} does not match the polygon")]
    BadPolygon {
        /// Index of the first vertex.
        seq: u16,
        /// Vertex count given.
        count: f32,
    },
}

impl ItemError {
    /// The item it is about.
    pub fn seq(&self) -> u16 {
        match self {
            ItemError::UnsupportedCommand { seq, .. }
            | ItemError::UnsupportedFrame { seq, .. }
            | ItemError::BadPosition { seq, .. }
            | ItemError::BadParam { seq, .. }
            | ItemError::JumpToNowhere { seq, .. }
            | ItemError::BadPolygon { seq, .. } => *seq,
        }
    }
}

impl fmt::Display for MissionType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MissionType::Mission => "mission",
            MissionType::Fence => "fence",
            MissionType::Rally => "rally",
        })
    }
}

fn list_name(t: MissionType) -> &'static str {
    match t {
        MissionType::Mission => "mission",
        MissionType::Fence => "fence",
        MissionType::Rally => "rally",
    }
}

/// Checks one item of a list of type `list` on its own.
pub fn validate_item(list: MissionType, seq: u16, item: &MissionItem) -> Result<(), ItemError> {
    use cmd::*;
    let c = item.command;
    let known = match list {
        MissionType::Mission => matches!(
            c,
            NAV_WAYPOINT
                | NAV_LOITER_UNLIM
                | NAV_LOITER_TIME
                | NAV_RETURN_TO_LAUNCH
                | NAV_LAND
                | NAV_TAKEOFF
                | NAV_DELAY
                | CONDITION_DELAY
                | DO_JUMP
                | DO_CHANGE_SPEED
                | DO_SET_HOME
                | DO_SET_ROI_LOCATION
                | DO_SET_ROI_NONE
                | DO_MOUNT_CONTROL
                | DO_SET_CAM_TRIGG_DIST
                | DO_GIMBAL_MANAGER_PITCHYAW
                | DO_GIMBAL_MANAGER_CONFIGURE
                | IMAGE_START_CAPTURE
                | IMAGE_STOP_CAPTURE
                | VIDEO_START_CAPTURE
                | VIDEO_STOP_CAPTURE
        ),
        MissionType::Fence => matches!(
            c,
            FENCE_POLYGON_VERTEX_INCLUSION
                | FENCE_POLYGON_VERTEX_EXCLUSION
                | FENCE_CIRCLE_INCLUSION
                | FENCE_CIRCLE_EXCLUSION
        ),
        MissionType::Rally => c == RALLY_POINT,
    };
    if !known {
        return Err(ItemError::UnsupportedCommand {
            seq,
            command: c,
            list: list_name(list),
        });
    }
    let positional = matches!(
        c,
        NAV_WAYPOINT
            | NAV_LOITER_UNLIM
            | NAV_LOITER_TIME
            | NAV_LAND
            | NAV_TAKEOFF
            | DO_SET_ROI_LOCATION
            | FENCE_POLYGON_VERTEX_INCLUSION
            | FENCE_POLYGON_VERTEX_EXCLUSION
            | FENCE_CIRCLE_INCLUSION
            | FENCE_CIRCLE_EXCLUSION
            | RALLY_POINT
    );
    if positional {
        let frame_ok = frame::is_global(item.frame) || item.frame == frame::LOCAL_NED;
        if !frame_ok {
            return Err(ItemError::UnsupportedFrame {
                seq,
                frame: item.frame,
                command: c,
            });
        }
        if frame::is_global(item.frame) {
            let (lat, lon) = (item.lat(), item.lon());
            // NAV_LAND and NAV_TAKEOFF may leave the position at 0/0 ("here").
            let here = item.x == 0 && item.y == 0 && matches!(c, NAV_LAND | NAV_TAKEOFF);
            if !here && !on_earth(lat, lon) {
                return Err(ItemError::BadPosition { seq, lat, lon });
            }
        }
        // Above mean sea level, home or the local origin: the limit holds for each.
        let z = f64::from(item.z);
        let z_bad = if z.is_finite() {
            z.abs() > ALTITUDE_LIMIT_M
        } else {
            !matches!(c, NAV_LAND)
        };
        if z_bad {
            return Err(ItemError::BadParam {
                seq,
                param: 7,
                value: f64::from(item.z),
            });
        }
    } else if !matches!(item.frame, frame::MISSION) && !frame::is_global(item.frame) {
        // DO_ items are sent with frame MISSION, or (by some planners) a global frame.
        return Err(ItemError::UnsupportedFrame {
            seq,
            frame: item.frame,
            command: c,
        });
    }
    let p = item.params;
    let bad = |param: u8, value: f32| ItemError::BadParam {
        seq,
        param,
        value: f64::from(value),
    };
    match c {
        NAV_WAYPOINT if p[0].is_finite() && p[0] < 0.0 => return Err(bad(1, p[0])),
        NAV_WAYPOINT if p[1].is_finite() && p[1] < 0.0 => return Err(bad(2, p[1])),
        NAV_LOITER_TIME if !(p[0].is_finite() && p[0] >= 0.0) => return Err(bad(1, p[0])),
        DO_CHANGE_SPEED if p[1].is_finite() && (p[1] > 50.0) => return Err(bad(2, p[1])),
        DO_JUMP if !(p[0].is_finite() && p[0] >= 0.0) => return Err(bad(1, p[0])),
        CONDITION_DELAY if !(p[0].is_finite() && p[0] >= 0.0) => return Err(bad(1, p[0])),
        NAV_DELAY if !p[0].is_finite() => return Err(bad(1, p[0])),
        // The time-of-day form: hour 0–23 or −1 (any), minute 0–59 or −1, second 0–59.
        NAV_DELAY if p[0] < 0.0 => {
            let whole = |x: f32, max: f32, any: bool| {
                x.is_finite()
                    && x.fract() == 0.0
                    && ((0.0..=max).contains(&x) || (any && x == -1.0))
            };
            if !whole(p[1], 23.0, true) {
                return Err(bad(2, p[1]));
            }
            if !whole(p[2], 59.0, true) {
                return Err(bad(3, p[2]));
            }
            if !whole(p[3], 59.0, false) {
                return Err(bad(4, p[3]));
            }
        }
        // Param 1 = 1: the current position; otherwise the item's, which must be one.
        DO_SET_HOME
            if (p[0].is_nan() || p[0] < 0.5)
                && frame::is_global(item.frame)
                && !on_earth(item.lat(), item.lon()) =>
        {
            return Err(ItemError::BadPosition {
                seq,
                lat: item.lat(),
                lon: item.lon(),
            });
        }
        // A radius of 0 is taken, as PX4 takes it (MAVSDK can send one beside a polygon): a
        // circle without area, which the fence ignores. NaN, infinite or negative is refused.
        FENCE_CIRCLE_INCLUSION | FENCE_CIRCLE_EXCLUSION if !(p[0].is_finite() && p[0] >= 0.0) => {
            return Err(bad(1, p[0]));
        }
        _ => {}
    }
    Ok(())
}

/// Checks a whole list: every item, jump targets, fence polygons.
pub fn validate(list: MissionType, items: &[MissionItem]) -> Result<(), ItemError> {
    for (i, item) in items.iter().enumerate() {
        let seq = i as u16;
        validate_item(list, seq, item)?;
        if item.command == cmd::DO_JUMP {
            let target = item.params[0] as i64;
            if target < 0 || target as usize >= items.len() || target as usize == i {
                return Err(ItemError::JumpToNowhere {
                    seq,
                    target,
                    count: items.len(),
                });
            }
        }
    }
    if list == MissionType::Fence {
        let mut i = 0;
        while i < items.len() {
            let it = &items[i];
            let polygon = matches!(
                it.command,
                cmd::FENCE_POLYGON_VERTEX_INCLUSION | cmd::FENCE_POLYGON_VERTEX_EXCLUSION
            );
            if !polygon {
                i += 1;
                continue;
            }
            let n = it.params[0];
            let count = n as usize;
            let ok = n.is_finite()
                && n >= 3.0
                && n.fract() == 0.0
                && i + count <= items.len()
                && items[i..i + count]
                    .iter()
                    .all(|v| v.command == it.command && v.params[0] == n);
            if !ok {
                return Err(ItemError::BadPolygon {
                    seq: i as u16,
                    count: n,
                });
            }
            i += count;
        }
    }
    Ok(())
}
