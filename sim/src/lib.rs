//! `t3-sim`: the Udwadia–Kalaba simulator of the T³-multirotor.
//!
//! Module map:
//! - [`math`]: ZYX rotations, the Euler-rate map `W` and `Ẇ·Θ̇`, Cardan angles;
//! - [`state`]: the generalised coordinates `q = [p_t, Θ_t, p_f, Θ_f]` and per-body kinematics;
//! - [`dynamics`]: the U-K model — mass matrix, constraints (point coincidence, Cardan or the
//!   paper's Euler-yaw), the full-rank and pseudoinverse solutions, Baumgarte stabilisation, the
//!   joint reaction force;
//! - [`integrator`]: fixed-step RK4.
pub mod bench;
pub mod dynamics;
pub mod integrator;
pub mod math;
pub mod state;
