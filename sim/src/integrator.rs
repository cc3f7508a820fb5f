//! Fixed-step integration of the constrained dynamics.

use crate::dynamics::{Accelerations, JointModel, Model, Wrenches};
use crate::state::{Kinematics, State};

/// Evaluates the state derivative: the constrained accelerations under the wrenches that
/// `forces(τ, kin)` returns, where `τ` is the time since the start of the step.
#[inline]
pub fn evaluate<F>(
    model: &Model,
    state: &State,
    tau: f64,
    forces: &mut F,
) -> (Kinematics, Accelerations)
where
    F: FnMut(f64, &State, &Kinematics) -> Wrenches,
{
    let kin = Kinematics::new(state);
    let wrenches = forces(tau, state, &kin);
    let acc = model.accelerations(state, &kin, &wrenches);
    (kin, acc)
}

/// The accelerations at an RK4 stage `stage` of the step from `base` (kinematics `base_kin`):
/// the stage's trigonometry from the step's ([`Kinematics::near`]).
#[inline]
fn evaluate_stage<F>(
    model: &Model,
    stage: &State,
    base: &State,
    base_kin: &Kinematics,
    tau: f64,
    forces: &mut F,
) -> Accelerations
where
    F: FnMut(f64, &State, &Kinematics) -> Wrenches,
{
    let kin = Kinematics::near(stage, base, base_kin);
    let wrenches = forces(tau, stage, &kin);
    model.accelerations(stage, &kin, &wrenches)
}

/// One classical Runge–Kutta (RK4) step of length `dt` from `state` (whose kinematics are
/// `kin`), given its first stage `k1` (the accelerations at `state`, τ = 0) — for callers that
/// evaluated them already.
#[inline]
pub fn rk4_step_from<F>(
    model: &Model,
    state: &State,
    kin: &Kinematics,
    k1: &Accelerations,
    dt: f64,
    mut forces: F,
) -> State
where
    F: FnMut(f64, &State, &Kinematics) -> Wrenches,
{
    rk4_rest(model, state, kin, k1, dt, &mut forces)
}

/// One classical Runge–Kutta (RK4) step of length `dt` from `state`. The force closure is called
/// four times, at `τ = 0, dt/2, dt/2, dt`, so time-varying inputs (motor lag) enter exactly.
/// No heap allocation.
#[inline]
pub fn rk4_step<F>(model: &Model, state: &State, dt: f64, mut forces: F) -> State
where
    F: FnMut(f64, &State, &Kinematics) -> Wrenches,
{
    let (kin, k1) = evaluate(model, state, 0.0, &mut forces);
    rk4_rest(model, state, &kin, &k1, dt, &mut forces)
}

#[inline]
fn rk4_rest<F>(
    model: &Model,
    state: &State,
    kin: &Kinematics,
    k1: &Accelerations,
    dt: f64,
    forces: &mut F,
) -> State
where
    F: FnMut(f64, &State, &Kinematics) -> Wrenches,
{
    let h2 = 0.5 * dt;
    let s2 = state.with(state.q + state.qd * h2, state.qd + k1.qdd * h2);
    let k2 = evaluate_stage(model, &s2, state, kin, h2, forces);
    let s3 = state.with(state.q + s2.qd * h2, state.qd + k2.qdd * h2);
    let k3 = evaluate_stage(model, &s3, state, kin, h2, forces);
    let s4 = state.with(state.q + s3.qd * dt, state.qd + k3.qdd * dt);
    let k4 = evaluate_stage(model, &s4, state, kin, dt, forces);
    let sixth = dt / 6.0;
    let mut next = state.with(
        state.q + (state.qd + (s2.qd + s3.qd) * 2.0 + s4.qd) * sixth,
        state.qd + (k1.qdd + (k2.qdd + k3.qdd) * 2.0 + k4.qdd) * sixth,
    );
    // Between steps, never inside one: a part near the Euler singularity gets a new chart (the
    // paper's yaw constraint is written in the global Euler angles, so that model keeps them).
    if model.joint_model == JointModel::Cardan {
        next.rebase_charts();
    }
    next
}
