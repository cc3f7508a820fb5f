//! The parameter table: declared once (name ≤ 16 chars, type, default, range, unit,
//! description), as PX4's `module.yaml`. Only INT32 and REAL32 types, as the clients expect.
//! The values are the flight core's gains, limits and modes; a change reaches the flight thread
//! between ticks.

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
#[derive(Debug, Clone, Copy, PartialEq)]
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
    },
    ParamDef {
        name: "MPC_Z_P",
        default: ParamValue::Real(1.5),
        min: 0.0,
        max: 10.0,
        unit: "1/s",
        description: "Vertical position error to velocity gain",
    },
    ParamDef {
        name: "MPC_XY_VEL_P_ACC",
        default: ParamValue::Real(4.0),
        min: 0.0,
        max: 20.0,
        unit: "1/s",
        description: "Horizontal velocity error to acceleration gain",
    },
    ParamDef {
        name: "MPC_Z_VEL_P_ACC",
        default: ParamValue::Real(4.0),
        min: 0.0,
        max: 20.0,
        unit: "1/s",
        description: "Vertical velocity error to acceleration gain",
    },
    ParamDef {
        name: "MPC_TILTMAX_AIR",
        default: ParamValue::Real(40.0),
        min: 5.0,
        max: 60.0,
        unit: "deg",
        description: "Largest tilt of the thrust (TGP) from vertical",
    },
    ParamDef {
        name: "MIS_TAKEOFF_ALT",
        default: ParamValue::Real(2.5),
        min: 0.5,
        max: 100.0,
        unit: "m",
        description: "Take-off altitude when the command gives none",
    },
    ParamDef {
        name: "RTL_RETURN_ALT",
        default: ParamValue::Real(10.0),
        min: 0.0,
        max: 150.0,
        unit: "m",
        description: "Return: climb to at least this height above home before flying back",
    },
    ParamDef {
        name: "MPC_XY_CRUISE",
        default: ParamValue::Real(5.0),
        min: 0.5,
        max: 15.0,
        unit: "m/s",
        description: "Horizontal speed of missions, go-to and return",
    },
    ParamDef {
        name: "COM_OF_LOSS_T",
        default: ParamValue::Real(1.0),
        min: 0.0,
        max: 60.0,
        unit: "s",
        description: "Offboard setpoints older than this: leave Offboard and hold",
    },
    ParamDef {
        name: "GF_ACTION",
        default: ParamValue::Int(2),
        min: 0.0,
        max: 5.0,
        unit: "",
        description: "Geofence breach: 0 nothing, 1 warn, 2 hold, 3 return, 5 land (4 is PX4's termination: treated as land)",
    },
    ParamDef {
        name: "GF_MAX_VER_DIST",
        default: ParamValue::Real(0.0),
        min: 0.0,
        max: 1000.0,
        unit: "m",
        description: "Largest height above home (0: no limit)",
    },
    ParamDef {
        name: "T3_FUSE_MODE",
        default: ParamValue::Int(0),
        min: 0.0,
        max: 1.0,
        unit: "",
        description: "Fuselage mode: 0 level, 1 follow (joint locked, a conventional quadrotor)",
    },
    ParamDef {
        name: "T3_SERVO_MODE",
        default: ParamValue::Int(0),
        min: 0.0,
        max: 1.0,
        unit: "",
        description: "Servo mode: 0 torque (the paper's law), 1 position (inverse linkage)",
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
    },
    ParamDef {
        name: "SYS_HITL",
        default: ParamValue::Int(0),
        min: 0.0,
        max: 0.0,
        unit: "",
        description: "Hardware in the loop (read-only): 0, off; the simulator runs in-process",
    },
    ParamDef {
        name: "SYS_HAS_MAG",
        default: ParamValue::Int(1),
        min: 1.0,
        max: 1.0,
        unit: "",
        description: "Magnetometers present (read-only): 1",
    },
    ParamDef {
        name: "CAL_GYRO0_ID",
        default: ParamValue::Int(1310988),
        min: 1310988.0,
        max: 1310988.0,
        unit: "",
        description: "Gyro id (read-only): non-zero, the first IMU is calibrated",
    },
    ParamDef {
        name: "CAL_ACC0_ID",
        default: ParamValue::Int(1310988),
        min: 1310988.0,
        max: 1310988.0,
        unit: "",
        description: "Accelerometer id (read-only): non-zero, calibrated",
    },
    ParamDef {
        name: "CAL_MAG0_ID",
        default: ParamValue::Int(197388),
        min: 197388.0,
        max: 197388.0,
        unit: "",
        description: "Magnetometer id (read-only): non-zero, calibrated",
    },
    ParamDef {
        name: "COM_RC_IN_MODE",
        default: ParamValue::Int(1),
        min: 1.0,
        max: 1.0,
        unit: "",
        description: "Manual input (read-only): 1, MAVLink MANUAL_CONTROL only (no RC receiver)",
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
        PARAMS.iter().position(|p| p.name == name)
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

#[cfg(test)]
mod tests {
    use super::*;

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
