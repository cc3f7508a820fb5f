//! The monitor's thresholds and actions ([`FailsafeParams`]), from the parameter table.

use super::Action;

/// Thresholds and actions (parameters; PX4's names where PX4 has the same one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailsafeParams {
    /// Ground-station link loss (NAV_DLL_ACT, PX4 numbering).
    pub link_action: Action,
    /// RC receiver loss (NAV_RCL_ACT, PX4 numbering); MAVLink stick loss holds (the commander).
    pub rc_action: Action,
    /// An RC receiver that has delivered frames and then none for this long is lost, s
    /// (COM_RC_LOSS_T).
    pub rc_loss_timeout: f64,
    /// Battery action (COM_LOW_BAT_ACT): 0 warn only, 2 land at critical, 3 return at critical
    /// and land at emergency.
    pub battery_action: i32,
    /// Remaining charge that is low, critical, emergency (BAT_LOW_THR, BAT_CRIT_THR,
    /// BAT_EMERGEN_THR), fractions.
    pub battery_thresholds: [f64; 3],
    /// GNSS accuracy worse than this is degraded, m (COM_POS_FS_EPH).
    pub gnss_eph: f64,
    /// No fix (or a degraded one) for this long is a fault, s (COM_POS_FS_DELAY).
    pub gnss_delay: f64,
    /// Saturation for this long is a fault, s (FD_SAT_T).
    pub saturation_time: f64,
    /// Roll and pitch of the thrust part beyond which the attitude has failed, degrees
    /// (FD_FAIL_R, FD_FAIL_P).
    pub attitude_limit_deg: [f64; 2],
    /// A joint this far from its command while its servo pushes is jammed, degrees
    /// (T3_FD_JAM_ANG; see [`t3_core::JointTracking`]).
    pub jam_angle_deg: f64,
    /// An IMU silent for this long is stale, s (T3_FD_IMU_T).
    pub imu_stale: f64,
}

impl Default for FailsafeParams {
    /// The parameter table's defaults (the table is their one source).
    fn default() -> Self {
        let mut p = Self {
            link_action: Action::None,
            rc_action: Action::None,
            rc_loss_timeout: 0.0,
            battery_action: 0,
            battery_thresholds: [0.0; 3],
            gnss_eph: 0.0,
            gnss_delay: 0.0,
            saturation_time: 0.0,
            attitude_limit_deg: [0.0; 2],
            jam_angle_deg: 0.0,
            imu_stale: 0.0,
        };
        for d in crate::params::PARAMS {
            if let crate::params::Apply::Failsafe(f) = d.apply {
                f(&mut p, d.default.nominal());
            }
        }
        p
    }
}
