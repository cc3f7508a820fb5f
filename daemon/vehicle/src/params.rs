//! The parameter table: declared once (name ≤ 16 chars, type, default, range, unit,
//! description), as PX4's `module.yaml`. Only INT32 and REAL32 types, as the clients expect.
//! The values are the flight core's gains, limits and modes; a change reaches the flight thread
//! between ticks.
//!
//! Over ~600 lines for a reason: the table is declarative (34 entries of eight fields each), and
//! `docs/parameters.md` is generated from it; one file keeps it the one source.

use t3_core::{FlightCore, FuselageMode, ServoMode};

use crate::commander::CommanderParams;
use crate::failsafe::{Action, FailsafeParams};

/// A parameter value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue {
    /// REAL32.
    Real(f32),
    /// INT32.
    Int(i32),
}

impl ParamValue {
    /// As f64.
    pub fn as_f64(self) -> f64 {
        match self {
            ParamValue::Real(x) => f64::from(x),
            ParamValue::Int(i) => f64::from(i),
        }
    }
    /// As f64, the decimal the table writes: the shortest decimal that reads back as this f32
    /// (0.15, not 0.15000000596). The defaults the commander and the monitor start from.
    pub fn nominal(self) -> f64 {
        match self {
            ParamValue::Real(x) => x.to_string().parse().unwrap_or(f64::from(x)),
            ParamValue::Int(i) => f64::from(i),
        }
    }
    /// The PARAM_VALUE field with bytewise encoding (an INT32's bits in the float).
    pub fn encode(self) -> f32 {
        match self {
            ParamValue::Real(x) => x,
            ParamValue::Int(i) => f32::from_bits(i as u32),
        }
    }
    /// Is it an INT32?
    pub fn is_int(self) -> bool {
        matches!(self, ParamValue::Int(_))
    }
}

/// One declared parameter.
#[derive(Debug, Clone, Copy)]
pub struct ParamDef {
    /// Name (≤ 16 characters).
    pub name: &'static str,
    /// Default (and type).
    pub default: ParamValue,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Unit.
    pub unit: &'static str,
    /// What it does.
    pub description: &'static str,
    /// A change takes effect only after a restart (none of ours yet: every value reaches the
    /// flight thread between ticks).
    pub reboot_required: bool,
    /// Where a change goes.
    pub apply: Apply,
}

/// Where a parameter's value goes when it changes (between ticks, on the flight thread): the
/// table says it once, so no name is matched anywhere else.
#[derive(Debug, Clone, Copy)]
pub enum Apply {
    /// The flight core's gains, limits and modes.
    Core(fn(&mut FlightCore, f64)),
    /// The commander's navigation tunables.
    Commander(fn(&mut CommanderParams, f64)),
    /// The failsafe monitor's thresholds and actions.
    Failsafe(fn(&mut FailsafeParams, f64)),
    /// The links: they read it from their own store (SYS_FAILURE_EN).
    Link,
    /// Nowhere: a read-only value reported as PX4 reports it (identity, calibration ids).
    Nothing,
}

/// The table.
pub const PARAMS: &[ParamDef] = &[
    ParamDef {
        name: "MPC_XY_P",
        default: ParamValue::Real(1.5),
        min: 0.0,
        max: 10.0,
        unit: "1/s",
        description: "Horizontal position error to velocity gain",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.position_params_mut().k_pos[0] = v),
    },
    ParamDef {
        name: "MPC_Z_P",
        default: ParamValue::Real(1.5),
        min: 0.0,
        max: 10.0,
        unit: "1/s",
        description: "Vertical position error to velocity gain",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.position_params_mut().k_pos[1] = v),
    },
    ParamDef {
        name: "MPC_XY_VEL_P_ACC",
        default: ParamValue::Real(4.0),
        min: 0.0,
        max: 20.0,
        unit: "1/s",
        description: "Horizontal velocity error to acceleration gain",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.position_params_mut().k_vel[0] = v),
    },
    ParamDef {
        name: "MPC_Z_VEL_P_ACC",
        default: ParamValue::Real(4.0),
        min: 0.0,
        max: 20.0,
        unit: "1/s",
        description: "Vertical velocity error to acceleration gain",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.position_params_mut().k_vel[1] = v),
    },
    ParamDef {
        name: "MPC_THR_HOVER",
        default: ParamValue::Real(0.5),
        min: 0.1,
        max: 0.8,
        unit: "",
        description: "Normalised thrust that hovers (offboard attitude thrust, Manual and Stabilized throttle): below it the collective scales to the weight, above it on to the rotors' maximum",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.hover_thrust = v),
    },
    ParamDef {
        name: "MPC_YAWRAUTO_MAX",
        default: ParamValue::Real(45.0),
        min: 5.0,
        max: 180.0,
        unit: "deg/s",
        description: "Largest heading rate in the automatic modes (take-off, hold, goto, mission, return, land, orbit)",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.yaw_rate_auto = v.to_radians()),
    },
    ParamDef {
        name: "MC_YAWRATE_MAX",
        default: ParamValue::Real(90.0),
        min: 5.0,
        max: 180.0,
        unit: "deg/s",
        description: "Largest heading rate of offboard setpoints (a heading or a heading rate) and of the yaw stick",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.yaw_rate_max = v.to_radians()),
    },
    ParamDef {
        name: "FLW_TGT_HT",
        default: ParamValue::Real(8.0),
        min: 8.0,
        max: 1000.0,
        unit: "m",
        description: "Follow Me: height above home (or above the target, FLW_TGT_ALT_M 2)",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.follow.height = v),
    },
    ParamDef {
        name: "FLW_TGT_DST",
        default: ParamValue::Real(8.0),
        min: 1.0,
        max: 1000.0,
        unit: "m",
        description: "Follow Me: horizontal distance from the target",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.follow.distance = v),
    },
    ParamDef {
        name: "FLW_TGT_FA",
        default: ParamValue::Real(180.0),
        min: -180.0,
        max: 180.0,
        unit: "deg",
        description: "Follow Me: angle from the target's course, clockwise (0 in front, 90 on its right, 180 behind)",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.follow.angle = v.to_radians()),
    },
    ParamDef {
        name: "FLW_TGT_ALT_M",
        default: ParamValue::Int(0),
        min: 0.0,
        max: 2.0,
        unit: "",
        description: "Follow Me altitude: 0 constant above home, 1 above the terrain (flat at home's height: as 0), 2 above the target's altitude (never below 2 m over home)",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.follow.altitude_mode = v as i32),
    },
    ParamDef {
        name: "FLW_TGT_MAX_VEL",
        default: ParamValue::Real(5.0),
        min: 0.0,
        max: 20.0,
        unit: "m/s",
        description: "Follow Me: largest speed round the target when the follow angle's place moves",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.follow.max_tangential_speed = v),
    },
    ParamDef {
        name: "FLW_TGT_RS",
        default: ParamValue::Real(0.1),
        min: 0.0,
        max: 1.0,
        unit: "",
        description: "Follow Me responsiveness: each target fix corrects the track by 1 - FLW_TGT_RS of the difference (lower follows faster, higher smooths more)",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.follow.responsiveness = v),
    },
    ParamDef {
        name: "MPC_TILTMAX_AIR",
        default: ParamValue::Real(40.0),
        min: 5.0,
        max: 60.0,
        unit: "deg",
        description: "Largest tilt of the thrust (TGP) from vertical",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.position_params_mut().tilt_max = v.to_radians()),
    },
    ParamDef {
        name: "MIS_TAKEOFF_ALT",
        default: ParamValue::Real(2.5),
        min: 0.5,
        max: 100.0,
        unit: "m",
        description: "Take-off altitude when the command gives none",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.takeoff_altitude = v),
    },
    ParamDef {
        name: "RTL_RETURN_ALT",
        default: ParamValue::Real(10.0),
        min: 0.0,
        max: 150.0,
        unit: "m",
        description: "Return: climb to at least this height above home before flying back",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.return_altitude = v),
    },
    ParamDef {
        name: "MPC_XY_CRUISE",
        default: ParamValue::Real(5.0),
        min: 0.5,
        max: 15.0,
        unit: "m/s",
        description: "Horizontal speed of missions, go-to and return",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.cruise_speed = v),
    },
    ParamDef {
        name: "COM_OF_LOSS_T",
        default: ParamValue::Real(1.0),
        min: 0.0,
        max: 60.0,
        unit: "s",
        description: "Offboard setpoints older than this: leave Offboard and hold",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.offboard_loss = v),
    },
    ParamDef {
        name: "COM_DISARM_PRFLT",
        default: ParamValue::Real(10.0),
        min: -1.0,
        max: 20.0,
        unit: "s",
        description: "Armed on the ground without taking off this long: disarm (0 or less: never)",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.disarm_preflight = v),
    },
    ParamDef {
        name: "GF_ACTION",
        default: ParamValue::Int(2),
        min: 0.0,
        max: 5.0,
        unit: "",
        description: "Geofence breach: 0 nothing, 1 warn, 2 hold, 3 return, 5 land (4 is PX4's termination: treated as land)",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.fence_action = v as i32),
    },
    ParamDef {
        name: "GF_MAX_VER_DIST",
        default: ParamValue::Real(0.0),
        min: 0.0,
        max: 1000.0,
        unit: "m",
        description: "Largest height above home (0: no limit)",
        reboot_required: false,
        apply: Apply::Commander(|p, v| p.fence_max_height = v),
    },
    ParamDef {
        name: "T3_FUSE_MODE",
        default: ParamValue::Int(0),
        min: 0.0,
        max: 1.0,
        unit: "",
        description: "Fuselage mode: 0 level, 1 follow (joint locked, a conventional quadrotor)",
        reboot_required: false,
        apply: Apply::Core(|c, v| {
            c.set_fuselage_mode(if v >= 0.5 {
                FuselageMode::Follow
            } else {
                FuselageMode::Level
            })
        }),
    },
    ParamDef {
        name: "T3_SERVO_MODE",
        default: ParamValue::Int(0),
        min: 0.0,
        max: 1.0,
        unit: "",
        description: "Servo mode: 0 torque (the paper's law), 1 position (inverse linkage)",
        reboot_required: false,
        apply: Apply::Core(|c, v| {
            c.set_servo_mode(if v >= 0.5 {
                ServoMode::Position
            } else {
                ServoMode::Torque
            })
        }),
    },
    // Failsafes (crate::failsafe): PX4's names and numbering where PX4 has the parameter.
    ParamDef {
        name: "NAV_DLL_ACT",
        default: ParamValue::Int(0),
        min: 0.0,
        max: 6.0,
        unit: "",
        description: "Ground-station link loss action: 0 none, 1 hold, 2 return, 3 land, 5 or 6 disarm (the loss is declared 10 s after the last heartbeat)",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.link_action = Action::from_px4_link(v as i32)),
    },
    ParamDef {
        name: "COM_LOW_BAT_ACT",
        default: ParamValue::Int(3),
        min: 0.0,
        max: 3.0,
        unit: "",
        description: "Battery failsafe: 0 warn only, 2 land at critical, 3 return at critical and land at emergency",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.battery_action = v as i32),
    },
    ParamDef {
        name: "BAT_LOW_THR",
        default: ParamValue::Real(0.15),
        min: 0.05,
        max: 0.5,
        unit: "",
        description: "Remaining charge that is low (a warning)",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.battery_thresholds[0] = v),
    },
    ParamDef {
        name: "BAT_CRIT_THR",
        default: ParamValue::Real(0.07),
        min: 0.05,
        max: 0.5,
        unit: "",
        description: "Remaining charge that is critical",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.battery_thresholds[1] = v),
    },
    ParamDef {
        name: "BAT_EMERGEN_THR",
        default: ParamValue::Real(0.05),
        min: 0.03,
        max: 0.5,
        unit: "",
        description: "Remaining charge that is an emergency",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.battery_thresholds[2] = v),
    },
    ParamDef {
        name: "COM_POS_FS_EPH",
        default: ParamValue::Real(5.0),
        min: 0.5,
        max: 50.0,
        unit: "m",
        description: "GNSS horizontal accuracy beyond which the position is degraded (land)",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.gnss_eph = v),
    },
    ParamDef {
        name: "COM_POS_FS_DELAY",
        default: ParamValue::Real(1.0),
        min: 0.2,
        max: 10.0,
        unit: "s",
        description: "How long the GNSS must be lost or degraded before the failsafe acts",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.gnss_delay = v),
    },
    ParamDef {
        name: "FD_FAIL_R",
        default: ParamValue::Real(60.0),
        min: 20.0,
        max: 180.0,
        unit: "deg",
        description: "Thrust-part roll beyond which the attitude has failed (disarm)",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.attitude_limit_deg[0] = v),
    },
    ParamDef {
        name: "FD_FAIL_P",
        default: ParamValue::Real(60.0),
        min: 20.0,
        max: 180.0,
        unit: "deg",
        description: "Thrust-part pitch beyond which the attitude has failed (disarm)",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.attitude_limit_deg[1] = v),
    },
    ParamDef {
        name: "T3_FD_SAT_T",
        default: ParamValue::Real(2.0),
        min: 0.2,
        max: 30.0,
        unit: "s",
        description: "How long the motors may stay saturated before the vehicle lands",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.saturation_time = v),
    },
    ParamDef {
        name: "NAV_RCL_ACT",
        default: ParamValue::Int(2),
        min: 0.0,
        max: 6.0,
        unit: "",
        description: "RC loss action (a receiver that delivered frames, silent for COM_RC_LOSS_T or in its own failsafe): 0 warn, 1 hold, 2 return, 3 land, 5 or 6 disarm",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.rc_action = Action::from_px4_link(v as i32)),
    },
    ParamDef {
        name: "COM_RC_LOSS_T",
        default: ParamValue::Real(0.5),
        min: 0.1,
        max: 35.0,
        unit: "s",
        description: "RC receiver silent for this long is lost",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.rc_loss_timeout = v),
    },
    ParamDef {
        name: "T3_FD_IMU_T",
        default: ParamValue::Real(0.03),
        min: 0.01,
        max: 1.0,
        unit: "s",
        description: "An IMU silent for this long has failed (the other stands in, land)",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.imu_stale = v),
    },
    ParamDef {
        name: "T3_FD_JAM_ANG",
        default: ParamValue::Real(5.0),
        min: 2.0,
        max: 30.0,
        unit: "deg",
        description: "Joint this far from its command for 0.5 s while its servo pushes: jammed (follow, land)",
        reboot_required: false,
        apply: Apply::Failsafe(|p, v| p.jam_angle_deg = v),
    },
    // The parameters QGroundControl's PX4 plugin reads on connection (it reports any that are
    // missing); they describe this vehicle and cannot be changed.
    ParamDef {
        name: "SYS_AUTOSTART",
        default: ParamValue::Int(4001),
        min: 4001.0,
        max: 4001.0,
        unit: "",
        description: "Airframe (PX4 numbering, read-only): 4001, a quadrotor; the T3 airframe is the vehicle file",
        reboot_required: false,
        apply: Apply::Nothing,
    },
    ParamDef {
        name: "CAL_GYRO0_XOFF",
        default: ParamValue::Real(0.0),
        min: -1.0,
        max: 1.0,
        unit: "rad/s",
        description: "Gyro offset of the thrust part's IMU, x axis (FRD), subtracted from its samples (the gyro calibration writes it)",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.imu_calibration_mut().gyro_offset[0][0] = v),
    },
    ParamDef {
        name: "CAL_GYRO0_YOFF",
        default: ParamValue::Real(0.0),
        min: -1.0,
        max: 1.0,
        unit: "rad/s",
        description: "Gyro offset of the thrust part's IMU, y axis (FRD), subtracted from its samples (the gyro calibration writes it)",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.imu_calibration_mut().gyro_offset[0][1] = v),
    },
    ParamDef {
        name: "CAL_GYRO0_ZOFF",
        default: ParamValue::Real(0.0),
        min: -1.0,
        max: 1.0,
        unit: "rad/s",
        description: "Gyro offset of the thrust part's IMU, z axis (FRD), subtracted from its samples (the gyro calibration writes it)",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.imu_calibration_mut().gyro_offset[0][2] = v),
    },
    ParamDef {
        name: "CAL_GYRO1_XOFF",
        default: ParamValue::Real(0.0),
        min: -1.0,
        max: 1.0,
        unit: "rad/s",
        description: "Gyro offset of the fuselage's IMU, x axis (FRD), subtracted from its samples (the gyro calibration writes it)",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.imu_calibration_mut().gyro_offset[1][0] = v),
    },
    ParamDef {
        name: "CAL_GYRO1_YOFF",
        default: ParamValue::Real(0.0),
        min: -1.0,
        max: 1.0,
        unit: "rad/s",
        description: "Gyro offset of the fuselage's IMU, y axis (FRD), subtracted from its samples (the gyro calibration writes it)",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.imu_calibration_mut().gyro_offset[1][1] = v),
    },
    ParamDef {
        name: "CAL_GYRO1_ZOFF",
        default: ParamValue::Real(0.0),
        min: -1.0,
        max: 1.0,
        unit: "rad/s",
        description: "Gyro offset of the fuselage's IMU, z axis (FRD), subtracted from its samples (the gyro calibration writes it)",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.imu_calibration_mut().gyro_offset[1][2] = v),
    },
    ParamDef {
        name: "SENS_BOARD_X_OFF",
        default: ParamValue::Real(0.0),
        min: -20.0,
        max: 20.0,
        unit: "deg",
        description: "The fuselage IMU's mounting roll in the fuselage (the level-horizon calibration writes it)",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.imu_calibration_mut().fp_level[0] = v.to_radians()),
    },
    ParamDef {
        name: "SENS_BOARD_Y_OFF",
        default: ParamValue::Real(0.0),
        min: -20.0,
        max: 20.0,
        unit: "deg",
        description: "The fuselage IMU's mounting pitch in the fuselage (the level-horizon calibration writes it)",
        reboot_required: false,
        apply: Apply::Core(|c, v| c.imu_calibration_mut().fp_level[1] = v.to_radians()),
    },
    ParamDef {
        name: "SYS_FAILURE_EN",
        default: ParamValue::Int(0),
        min: 0.0,
        max: 1.0,
        unit: "",
        description: "Failure injection (MAV_CMD_INJECT_FAILURE) allowed: 1 yes, 0 no (PX4's default); only the simulator injects failures",
        reboot_required: false,
        apply: Apply::Link,
    },
    ParamDef {
        name: "SYS_HITL",
        default: ParamValue::Int(0),
        min: 0.0,
        max: 0.0,
        unit: "",
        description: "Hardware in the loop (read-only): 0, off; the simulator runs in-process",
        reboot_required: false,
        apply: Apply::Nothing,
    },
    ParamDef {
        name: "SYS_HAS_MAG",
        default: ParamValue::Int(1),
        min: 1.0,
        max: 1.0,
        unit: "",
        description: "Magnetometers present (read-only): 1",
        reboot_required: false,
        apply: Apply::Nothing,
    },
    ParamDef {
        name: "CAL_GYRO0_ID",
        default: ParamValue::Int(1310988),
        min: 1310988.0,
        max: 1310988.0,
        unit: "",
        description: "Gyro id (read-only): non-zero, the first IMU is calibrated",
        reboot_required: false,
        apply: Apply::Nothing,
    },
    ParamDef {
        name: "CAL_ACC0_ID",
        default: ParamValue::Int(1310988),
        min: 1310988.0,
        max: 1310988.0,
        unit: "",
        description: "Accelerometer id (read-only): non-zero, calibrated",
        reboot_required: false,
        apply: Apply::Nothing,
    },
    ParamDef {
        name: "CAL_MAG0_ID",
        default: ParamValue::Int(197388),
        min: 197388.0,
        max: 197388.0,
        unit: "",
        description: "Magnetometer id (read-only): non-zero, calibrated",
        reboot_required: false,
        apply: Apply::Nothing,
    },
    ParamDef {
        name: "COM_RC_IN_MODE",
        default: ParamValue::Int(1),
        min: 1.0,
        max: 1.0,
        unit: "",
        description: "Manual input (read-only): 1, MAVLink MANUAL_CONTROL only (no RC receiver)",
        reboot_required: false,
        apply: Apply::Nothing,
    },
];

/// Why a set was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamRefusal {
    /// No such parameter.
    DoesNotExist,
    /// Outside `[min, max]`, or not finite.
    OutOfRange,
    /// INT32 given for REAL32 or the reverse.
    TypeMismatch,
}

/// The index of the parameter called `name` in [`PARAMS`].
pub fn index_of(name: &str) -> Option<usize> {
    PARAMS.iter().position(|p| p.name == name)
}

/// Every parameter at its default, as (index, value).
pub fn defaults() -> Vec<(usize, ParamValue)> {
    PARAMS.iter().map(|p| p.default).enumerate().collect()
}

/// The present values.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamStore {
    values: Vec<ParamValue>,
}

impl Default for ParamStore {
    fn default() -> Self {
        Self {
            values: PARAMS.iter().map(|p| p.default).collect(),
        }
    }
}

impl ParamStore {
    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.values.len()
    }
    /// Empty table.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
    /// Index of a name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        index_of(name)
    }
    /// Name and value of an index.
    pub fn get(&self, index: usize) -> Option<(&'static str, ParamValue)> {
        Some((PARAMS.get(index)?.name, *self.values.get(index)?))
    }
    /// Sets a value that was validated already (parameters at start).
    pub fn set_index(&mut self, index: usize, value: ParamValue) {
        if let Some(v) = self.values.get_mut(index) {
            *v = value;
        }
    }

    /// Sets a parameter from its wire form (`raw` bytewise-encoded, `is_int` its declared type).
    pub fn set(
        &mut self,
        name: &str,
        raw: f32,
        is_int: bool,
    ) -> Result<(usize, ParamValue), ParamRefusal> {
        let i = self.index_of(name).ok_or(ParamRefusal::DoesNotExist)?;
        let def = &PARAMS[i];
        if def.default.is_int() != is_int {
            return Err(ParamRefusal::TypeMismatch);
        }
        let v = if is_int {
            ParamValue::Int(raw.to_bits() as i32)
        } else {
            ParamValue::Real(raw)
        };
        let x = v.as_f64();
        if !x.is_finite() || x < def.min || x > def.max {
            return Err(ParamRefusal::OutOfRange);
        }
        self.values[i] = v;
        Ok((i, v))
    }
}

/// The table as Markdown (`docs/parameters.md` is this, kept in step by a test).
pub fn markdown() -> String {
    let mut out = String::from(
        "# Parameters\n\nGenerated from the table in `daemon/vehicle/src/params.rs` (a test keeps this file in \
         step: `T3_UPDATE_DOCS=1 cargo test -p t3-vehicle --lib params` rewrites it). Set them over \
         MAVLink (QGroundControl's parameter editor, `PARAM_SET`) or in `t3d --config`'s \
         `[params]`; with a state directory they persist (`MAV_CMD_PREFLIGHT_STORAGE` saves, \
         reloads or resets them).\n\n| name | type | default | min | max | unit | reboot | description |\n|---|---|---|---|---|---|---|---|\n",
    );
    for p in PARAMS {
        let (ty, default) = match p.default {
            ParamValue::Int(i) => ("INT32", i.to_string()),
            ParamValue::Real(x) => ("REAL32", format!("{x}")),
        };
        out += &format!(
            "| `{}` | {ty} | {default} | {} | {} | {} | {} | {} |\n",
            p.name,
            p.min,
            p.max,
            p.unit,
            if p.reboot_required { "yes" } else { "no" },
            p.description
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_goes_somewhere_or_says_it_is_read_only() {
        for d in PARAMS {
            let read_only = d.description.contains("read-only");
            assert_eq!(matches!(d.apply, Apply::Nothing), read_only, "{}", d.name);
        }
    }

    /// The commander's and the monitor's defaults come from the table; these are the values
    /// they had when each kept its own copy (behaviour unchanged).
    #[test]
    fn the_commander_and_the_monitor_start_from_the_table() {
        let c = CommanderParams::default();
        assert_eq!(
            (
                c.takeoff_altitude,
                c.return_altitude,
                c.cruise_speed,
                c.offboard_loss,
                c.fence_action,
                c.fence_max_height
            ),
            (2.5, 10.0, 5.0, 1.0, 2, 0.0)
        );
        assert_eq!(
            FailsafeParams::default(),
            FailsafeParams {
                link_action: Action::None,
                rc_action: Action::Return,
                rc_loss_timeout: 0.5,
                battery_action: 3,
                battery_thresholds: [0.15, 0.07, 0.05],
                gnss_eph: 5.0,
                gnss_delay: 1.0,
                saturation_time: 2.0,
                attitude_limit_deg: [60.0, 60.0],
                jam_angle_deg: 5.0,
                imu_stale: 0.03,
            }
        );
    }

    /// The flight core (below this crate, it cannot read the table) starts where the table
    /// says: its defaults applied to a fresh core change nothing.
    #[test]
    fn the_core_starts_at_the_tables_defaults() {
        let vehicle = t3_config::Vehicle::default();
        for d in PARAMS {
            if let Apply::Core(f) = d.apply {
                let mut c = FlightCore::new(&vehicle, FuselageMode::Level, ServoMode::Torque);
                let before = (*c.position_params_mut(), c.fuselage_mode(), c.servo_mode());
                f(&mut c, d.default.as_f64());
                let after = (*c.position_params_mut(), c.fuselage_mode(), c.servo_mode());
                assert_eq!(before, after, "{} default differs from the core's", d.name);
            }
        }
    }

    /// A change to the end of its range away from the default moves its target.
    #[test]
    fn a_change_reaches_what_the_table_says() {
        let vehicle = t3_config::Vehicle::default();
        for d in PARAMS {
            let v = if d.max > d.default.as_f64() {
                d.max
            } else {
                d.min
            };
            let moved = match d.apply {
                Apply::Commander(f) => {
                    let mut p = CommanderParams::default();
                    f(&mut p, v);
                    p != CommanderParams::default()
                }
                Apply::Failsafe(f) => {
                    let mut p = FailsafeParams::default();
                    f(&mut p, v);
                    p != FailsafeParams::default()
                }
                Apply::Core(f) => {
                    let mut c = FlightCore::new(&vehicle, FuselageMode::Level, ServoMode::Torque);
                    let now = |c: &mut FlightCore| {
                        (
                            *c.position_params_mut(),
                            c.fuselage_mode(),
                            c.servo_mode(),
                            *c.imu_calibration_mut(),
                        )
                    };
                    let before = now(&mut c);
                    f(&mut c, v);
                    before != now(&mut c)
                }
                // The links read it (the failure-injection flow tests it).
                Apply::Link | Apply::Nothing => true,
            };
            assert!(moved, "{} = {v} changed nothing", d.name);
        }
    }

    #[test]
    fn docs_parameters_md_is_the_table() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/parameters.md");
        let now = markdown();
        if std::env::var_os("T3_UPDATE_DOCS").is_some() {
            #[allow(clippy::unwrap_used)]
            std::fs::write(path, &now).unwrap();
            return;
        }
        let doc = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            doc == now,
            "docs/parameters.md is not the table: T3_UPDATE_DOCS=1 cargo test -p t3-vehicle --lib params"
        );
    }

    #[test]
    fn names_fit_and_defaults_lie_in_range() {
        for p in PARAMS {
            assert!(p.name.len() <= 16, "{}", p.name);
            assert!((p.min..=p.max).contains(&p.default.as_f64()), "{}", p.name);
        }
    }

    #[test]
    fn set_checks_name_type_and_range() {
        let mut s = ParamStore::default();
        assert_eq!(
            s.set("MPC_XY_P", 2.0, false),
            Ok((0, ParamValue::Real(2.0)))
        );
        assert_eq!(
            s.set("MPC_XY_P", 20.0, false),
            Err(ParamRefusal::OutOfRange)
        );
        assert_eq!(
            s.set("MPC_XY_P", f32::NAN, false),
            Err(ParamRefusal::OutOfRange)
        );
        assert_eq!(s.set("NOPE", 1.0, false), Err(ParamRefusal::DoesNotExist));
        assert_eq!(
            s.set("T3_FUSE_MODE", f32::from_bits(1), true).map(|x| x.1),
            Ok(ParamValue::Int(1))
        );
        assert_eq!(
            s.set("T3_FUSE_MODE", 1.0, false),
            Err(ParamRefusal::TypeMismatch)
        );
        assert_eq!(
            s.set("T3_FUSE_MODE", f32::from_bits(7), true),
            Err(ParamRefusal::OutOfRange)
        );
    }
}
