//! The battery: open-circuit voltage falling linearly with the charge used, sag across the
//! internal resistance, and a momentum-theory power model of the rotors.

use crate::truth::BatteryTruth;

/// Battery pack state.
#[derive(Debug, Clone, PartialEq)]
pub struct Battery {
    cfg: t3_config::Battery,
    /// Electrical watts per N^1.5 of rotor thrust: `1 / (η·√(2ρA))`.
    power_coeff: f64,
    consumed_mah: f64,
    current: f64,
    voltage: f64,
}

impl Battery {
    /// A full battery of `vehicle`.
    pub fn new(vehicle: &t3_config::Vehicle) -> Self {
        let b = &vehicle.battery;
        let area = std::f64::consts::PI * vehicle.rotors.prop_radius.max(1e-3).powi(2);
        let power_coeff =
            1.0 / (b.propulsive_efficiency * (2.0 * vehicle.aero.air_density * area).sqrt());
        Self {
            cfg: b.clone(),
            power_coeff,
            consumed_mah: 0.0,
            current: b.avionics_current,
            voltage: b.cells as f64 * b.cell_full_v,
        }
    }

    fn open_circuit(&self) -> f64 {
        let remaining = (1.0 - self.consumed_mah / self.cfg.capacity_mah).clamp(0.0, 1.0);
        let c = &self.cfg;
        c.cells as f64 * (c.cell_empty_v + (c.cell_full_v - c.cell_empty_v) * remaining)
    }

    /// Draws the power of rotor thrusts `thrust` (N) for `dt` seconds.
    pub fn step(&mut self, thrust: &[f64; 4], dt: f64) {
        let power: f64 = thrust
            .iter()
            .map(|f| {
                // f^1.5 as f·√f: a square root instead of `powf` (which was 1.3 % of a
                // lockstep run), equal to within an ulp or two.
                let f = f.max(0.0);
                self.power_coeff * (f * f.sqrt())
            })
            .sum();
        let v_oc = self.open_circuit();
        // Terminal voltage from the last current (no algebraic loop); current from the power.
        let v = (v_oc - self.current * self.cfg.internal_resistance).max(0.1 * v_oc);
        self.current = power / v + self.cfg.avionics_current;
        self.voltage = (v_oc - self.current * self.cfg.internal_resistance).max(0.0);
        self.consumed_mah += self.current * dt / 3.6;
    }

    /// Sets the charge left to `fraction` of the capacity (clamped to 0…1): a pack that starts
    /// part-used, or a cell that fails.
    pub fn set_remaining(&mut self, fraction: f64) {
        let f = if fraction.is_finite() {
            fraction.clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.consumed_mah = (1.0 - f) * self.cfg.capacity_mah;
    }

    /// The battery's truth.
    pub fn truth(&self) -> BatteryTruth {
        BatteryTruth {
            voltage: self.voltage,
            current: self.current,
            consumed_mah: self.consumed_mah,
            remaining: (1.0 - self.consumed_mah / self.cfg.capacity_mah).clamp(0.0, 1.0),
        }
    }
}
