//! The step-cost workload shared by `t3-sim bench` and the criterion benchmark: the U-K model
//! under RK4 at dt = 1 ms, hover thrust with a slow varying differential and servo torques, so
//! every step takes a different input near hover.

use crate::dynamics::{Accelerations, Model, Wrenches};
use crate::integrator::{evaluate, rk4_step};
use crate::math::Vec3;
use crate::state::{Kinematics, State};

/// A running near-hover workload.
#[derive(Debug, Clone)]
pub struct HoverBench {
    model: Model,
    arm: f64,
    k_m: f64,
    hover: f64,
    state: State,
    step: u64,
    dt: f64,
}

impl HoverBench {
    /// A workload for `vehicle`, starting level at rest.
    pub fn new(vehicle: &t3_config::Vehicle) -> Self {
        let model = Model::from_vehicle(vehicle);
        let state = model.state_at_rest(Vec3::new(0.0, 0.0, -10.0), Vec3::zeros(), 0.0, 0.0);
        Self {
            hover: vehicle.hover_thrust_per_rotor(),
            arm: vehicle.rotors.arm,
            k_m: vehicle.rotors.yaw_moment_coeff,
            model,
            state,
            step: 0,
            dt: 1e-3,
        }
    }

    fn inputs(&self) -> ([f64; 4], f64, f64) {
        // Periodic in the step count, so the workload stays near hover for any number of steps.
        let phase = (self.step % 4000) as f64 * (std::f64::consts::TAU / 4000.0);
        let (s, c) = phase.sin_cos();
        let h = self.hover;
        let d = 0.01 * h;
        (
            [h + d * s, h - d * s, h + d * c, h - d * c],
            0.02 * c,
            -0.02 * s,
        )
    }

    /// One RK4 step; returns the new state.
    pub fn step(&mut self) -> State {
        let (f, roll, pitch) = self.inputs();
        let (model, arm, k_m) = (&self.model, self.arm, self.k_m);
        self.state = rk4_step(model, &self.state, self.dt, |_, _, kin: &Kinematics| {
            let mut w = Wrenches::default();
            w.add_gravity(model);
            w.add_rotors(kin, arm, k_m, &f);
            w.add_joint_torque(kin, roll, pitch);
            w
        });
        self.step += 1;
        if self.step.is_multiple_of(4000) {
            // Start over, so the vehicle never drifts away from the hover workload.
            self.state = model.state_at_rest(Vec3::new(0.0, 0.0, -10.0), Vec3::zeros(), 0.0, 0.0);
        }
        self.state
    }

    /// One evaluation of the constrained accelerations (a quarter of an RK4 step).
    pub fn evaluate(&self) -> Accelerations {
        let (f, roll, pitch) = self.inputs();
        let (model, arm, k_m) = (&self.model, self.arm, self.k_m);
        let (_, acc) = evaluate(model, &self.state, 0.0, &mut |_, _, kin: &Kinematics| {
            let mut w = Wrenches::default();
            w.add_gravity(model);
            w.add_rotors(kin, arm, k_m, &f);
            w.add_joint_torque(kin, roll, pitch);
            w
        });
        acc
    }
}
