//! The faults the monitor knows (their names and the texts an operator reads), the actions they
//! ask for (PX4's escalation, and PX4's numbers for the link-loss actions), and a set of faults.

/// A fault the monitor detects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Fault {
    /// The ground station's heartbeats stopped (after the link's loss time).
    GcsLink = 0,
    /// Offboard setpoints stopped in Offboard mode (the commander holds).
    Offboard,
    /// Stick input stopped in a stick mode, or the RC receiver reports failsafe.
    Rc,
    /// Battery below BAT_LOW_THR.
    BatteryLow,
    /// Battery below BAT_CRIT_THR.
    BatteryCritical,
    /// Battery below BAT_EMERGEN_THR.
    BatteryEmergency,
    /// Outside the geofence (the commander acts on GF_ACTION).
    Geofence,
    /// No GNSS fix for COM_POS_FS_DELAY.
    GnssLost,
    /// GNSS horizontal accuracy worse than COM_POS_FS_EPH.
    GnssDegraded,
    /// The thrust part's IMU is stale, stuck or implausible.
    ImuTgp,
    /// The fuselage's IMU is stale, stuck or implausible.
    ImuFp,
    /// The servos give no feedback, or the fuselage cannot be held level (jammed).
    Servo,
    /// The motors have been saturated for longer than FD_SAT_T.
    MotorSaturation,
    /// The attitude left what the controllers can hold (a motor failure): FD_FAIL_R/FD_FAIL_P.
    MotorFailure,
    /// The estimator disagrees with its measurements (GNSS rejected, or a reset in flight).
    Estimator,
}

/// Every fault, in order.
pub const FAULTS: [Fault; 15] = [
    Fault::GcsLink,
    Fault::Offboard,
    Fault::Rc,
    Fault::BatteryLow,
    Fault::BatteryCritical,
    Fault::BatteryEmergency,
    Fault::Geofence,
    Fault::GnssLost,
    Fault::GnssDegraded,
    Fault::ImuTgp,
    Fault::ImuFp,
    Fault::Servo,
    Fault::MotorSaturation,
    Fault::MotorFailure,
    Fault::Estimator,
];

macro_rules! texts {
    ($f:literal) => {
        [
            concat!($f),
            concat!($f, ": warning"),
            concat!($f, ": holding"),
            concat!($f, ": returning"),
            concat!($f, ": landing"),
            concat!($f, ": disarming"),
        ]
    };
}

/// STATUSTEXT of each fault with each action.
const TEXTS: [[&str; 6]; 15] = [
    texts!("Failsafe: ground station link lost"),
    texts!("Failsafe: offboard setpoints lost"),
    texts!("Failsafe: manual control lost"),
    texts!("Failsafe: battery low"),
    texts!("Failsafe: battery critical"),
    texts!("Failsafe: battery emergency"),
    texts!("Failsafe: geofence breached"),
    texts!("Failsafe: GNSS lost"),
    texts!("Failsafe: GNSS accuracy degraded"),
    texts!("Failsafe: thrust-part IMU failed, using the fuselage IMU through the joint"),
    texts!("Failsafe: fuselage IMU failed, using the thrust-part IMU through the joint"),
    texts!("Failsafe: servo failure, fuselage locked (follow)"),
    texts!("Failsafe: motors saturated"),
    texts!("Failsafe: attitude failure (motor?)"),
    texts!("Failsafe: estimator inconsistent"),
];

impl Fault {
    /// Short name (the log's and the scenarios').
    pub fn name(self) -> &'static str {
        match self {
            Fault::GcsLink => "gcs_link",
            Fault::Offboard => "offboard",
            Fault::Rc => "rc",
            Fault::BatteryLow => "battery_low",
            Fault::BatteryCritical => "battery_critical",
            Fault::BatteryEmergency => "battery_emergency",
            Fault::Geofence => "geofence",
            Fault::GnssLost => "gnss_lost",
            Fault::GnssDegraded => "gnss_degraded",
            Fault::ImuTgp => "imu_tgp",
            Fault::ImuFp => "imu_fp",
            Fault::Servo => "servo",
            Fault::MotorSaturation => "motor_saturation",
            Fault::MotorFailure => "motor_failure",
            Fault::Estimator => "estimator",
        }
    }

    /// The STATUSTEXT of this fault taking `action`.
    pub fn text(self, action: Action) -> &'static str {
        TEXTS[self as usize][action as usize]
    }
}

/// What a failsafe does, least to most severe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
#[repr(u8)]
pub enum Action {
    /// Nothing.
    #[default]
    None = 0,
    /// Tell the ground station.
    Warn,
    /// Stop and hold position.
    Hold,
    /// Return to home (or the nearest rally point) and land.
    Return,
    /// Land where it is.
    Land,
    /// Stop the motors.
    Disarm,
}

impl Action {
    /// From PX4's NAV_DLL_ACT / NAV_RCL_ACT numbering: 0 disabled, 1 hold, 2 return, 3 land,
    /// 5 terminate (disarm here), 6 disarm.
    pub fn from_px4_link(v: i32) -> Self {
        match v {
            1 => Action::Hold,
            2 => Action::Return,
            3 => Action::Land,
            5 | 6 => Action::Disarm,
            _ => Action::None,
        }
    }

    /// Name, for the log and the reports.
    pub fn name(self) -> &'static str {
        match self {
            Action::None => "none",
            Action::Warn => "warn",
            Action::Hold => "hold",
            Action::Return => "return",
            Action::Land => "land",
            Action::Disarm => "disarm",
        }
    }
}

/// A set of faults (a bit per [`Fault`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct FaultSet(pub u32);

impl FaultSet {
    /// Is `f` in it?
    pub fn contains(self, f: Fault) -> bool {
        self.0 & (1 << f as u32) != 0
    }
    pub(super) fn set(&mut self, f: Fault, on: bool) {
        if on {
            self.0 |= 1 << f as u32;
        } else {
            self.0 &= !(1 << f as u32);
        }
    }
    /// None at all?
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The faults in it, in order.
    pub fn iter(self) -> impl Iterator<Item = Fault> {
        FAULTS.into_iter().filter(move |f| self.contains(*f))
    }
}
