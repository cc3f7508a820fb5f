//! The battery model: the charge left from the voltage at rest and the charge drawn since.

/// Battery model of the monitor: remaining charge from the load-compensated voltage and from
/// the charge drawn, the smaller of the two (as PX4's battery estimator, simplified).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryModel {
    /// Series cells.
    pub cells: f64,
    /// Cell voltage full, V.
    pub cell_full_v: f64,
    /// Cell voltage empty, V.
    pub cell_empty_v: f64,
    /// Internal resistance of the pack, Ω.
    pub internal_resistance: f64,
    /// Capacity, mAh.
    pub capacity_mah: f64,
}

impl BatteryModel {
    /// The model of `vehicle`'s battery.
    pub fn of(vehicle: &t3_config::Vehicle) -> Self {
        let b = &vehicle.battery;
        Self {
            cells: b.cells as f64,
            cell_full_v: b.cell_full_v,
            cell_empty_v: b.cell_empty_v,
            internal_resistance: b.internal_resistance,
            capacity_mah: b.capacity_mah,
        }
    }

    /// Remaining fraction by voltage (`current` NaN: no load compensation).
    pub fn by_voltage(&self, voltage: f64, current: f64) -> f64 {
        let i = if current.is_finite() {
            current.max(0.0)
        } else {
            0.0
        };
        let cell = (voltage + i * self.internal_resistance) / self.cells.max(1.0);
        ((cell - self.cell_empty_v) / (self.cell_full_v - self.cell_empty_v).max(1e-3))
            .clamp(0.0, 1.0)
    }
}
