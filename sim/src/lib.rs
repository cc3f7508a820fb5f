//! `t3-sim`: the Udwadia–Kalaba simulator of the T³-multirotor.
//!
//! Module map:
//! - [`math`]: ZYX rotations, the Euler-rate map `W` and `Ẇ·Θ̇`, Cardan angles;
//! - [`state`]: the generalised coordinates `q = [p_t, Θ_t, p_f, Θ_f]` and per-body kinematics;
//! - [`dynamics`]: the U-K model — mass matrix, constraints (point coincidence, Cardan or the
//!   paper's Euler-yaw), the full-rank and pseudoinverse solutions, Baumgarte stabilisation, the
//!   joint reaction force;
//! - [`integrator`]: fixed-step RK4;
//! - [`linkage`], [`servo`]: the servo–linkage mechanism (Fig. 3–4) and the servo actuator;
//! - [`environment`]: ground plane with contact and friction, wind;
//! - [`power`], [`sensors`], [`rng`]: battery, seeded sensor models, the noise generator;
//! - [`world`]: [`World`], everything together, stepped in lockstep; [`truth`]: what it reports;
//! - [`replay`]: the open-loop replay of the `t3-sim` binary; [`bench`](mod@bench): its step-cost workload.
//!
//! Two ways in. A researcher studying the paper's dynamics takes the raw model:
//!
//! ```
//! use t3_sim::dynamics::{Model, Wrenches};
//! use t3_sim::integrator::rk4_step;
//! use t3_sim::math::Vec3;
//!
//! let vehicle = t3_config::Vehicle::default();
//! let model = Model::from_vehicle(&vehicle);
//! let hover = vehicle.hover_thrust_per_rotor();
//! let mut s = model.state_at_rest(Vec3::new(0.0, 0.0, -10.0), Vec3::zeros(), 0.0, 0.0);
//! for _ in 0..100 {
//!     s = rk4_step(&model, &s, 1e-3, |_, _, kin| {
//!         let mut w = Wrenches::default();
//!         w.add_gravity(&model);
//!         w.add_rotors(kin, vehicle.rotors.arm, vehicle.rotors.yaw_moment_coeff, &[hover; 4]);
//!         w.add_joint_torque(kin, 0.0, 0.01); // 0.01 N·m on the FP about the pitch axis
//!         w
//!     });
//! }
//! assert!(s.q[10] > 0.0 && s.q[4] < 0.0); // the FP pitched up, the TGP the other way
//! ```
//!
//! A flight stack takes the [`World`]:
//!
//! ```
//! use t3_sim::world::{Input, World, WorldParams};
//! let mut world = World::new(&t3_config::Vehicle::default(), WorldParams::default()).unwrap();
//! let samples = world.step(&Input::default()).unwrap();
//! assert!(samples.imu_fp.is_some()); // the IMUs run at 1 kHz
//! ```
//!
//! Conventions: `shared/T3-MODEL.md` (NED, FRD, ZYX, PX4 rotor numbering, servo torques on the FP).

pub mod bench;
pub mod dynamics;
pub mod environment;
pub mod integrator;
pub mod linkage;
pub mod math;
pub mod power;
pub mod replay;
pub mod rng;
pub mod sensors;
pub mod servo;
pub mod state;
pub mod truth;
pub mod world;

pub use world::World;
