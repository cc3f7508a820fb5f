//! The world around the vehicle: a ground plane of configurable slope with compliant contact and
//! Coulomb friction, and wind (steady plus seeded gusts).

use crate::dynamics::Wrenches;
use crate::math::Vec3;
use crate::rng::Rng;
use crate::state::{Kinematics, Part};

/// A flat ground plane, possibly sloped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundPlane {
    /// NED z of the plane below the NED origin, m (0: the origin lies on the ground).
    pub z: f64,
    /// Slope angle, rad (0: level).
    pub slope: f64,
    /// Direction the ground falls toward (downhill azimuth), rad from north, clockwise.
    pub downhill: f64,
}

impl Default for GroundPlane {
    fn default() -> Self {
        Self {
            z: 0.0,
            slope: 0.0,
            downhill: 0.0,
        }
    }
}

impl GroundPlane {
    /// Unit normal pointing out of the ground (NED: mostly −z).
    pub fn normal(&self) -> Vec3 {
        let (ss, cs) = self.slope.sin_cos();
        let (sd, cd) = self.downhill.sin_cos();
        Vec3::new(ss * cd, ss * sd, -cs)
    }

    /// Height of `p` above the plane along the normal, m (negative: penetration).
    #[inline]
    pub fn height(&self, p: &Vec3, normal: &Vec3) -> f64 {
        normal.dot(&(p - Vec3::new(0.0, 0.0, self.z)))
    }

    /// NED z of the ground at a horizontal position.
    pub fn z_at(&self, north: f64, east: f64) -> f64 {
        let (sd, cd) = self.downhill.sin_cos();
        self.z + self.slope.tan() * (north * cd + east * sd)
    }
}

/// Parameters of the contact model (per point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    /// Normal stiffness, N/m.
    pub stiffness: f64,
    /// Normal damping, N·s/m.
    pub damping: f64,
    /// Coulomb coefficient.
    pub friction: f64,
    /// Stick-spring stiffness, N/m.
    pub tangential_stiffness: f64,
    /// Stick damping, N·s/m.
    pub tangential_damping: f64,
}

/// One contact point fixed in a body, with its friction anchor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// The body it is fixed in.
    pub part: Part,
    /// Position in the body frame from the COM, m.
    pub r: Vec3,
    /// Stick anchor on the ground while in contact (world).
    anchor: Option<Vec3>,
}

/// The contact points of the vehicle against one ground plane. Friction is a stick spring to an
/// anchor that slides when the spring force would exceed `μ·F_n` (a bristle model): true static
/// friction, so a vehicle stands still on a slope steeper than zero and flatter than `atan μ`.
#[derive(Debug, Clone, PartialEq)]
pub struct Contacts {
    /// The ground.
    pub ground: GroundPlane,
    normal: Vec3,
    params: ContactParams,
    points: Vec<ContactPoint>,
    /// The farthest contact point of each part from its origin (TGP, FP), m: a part whose origin
    /// is higher than that above the ground touches nowhere, and its points are not looked at.
    reach: [f64; 2],
}

/// The force of one point this evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PointForce {
    force: Vec3,
    world: Vec3,
    normal_force: f64,
}

impl Contacts {
    /// Contact set on `ground` for the given points (allocated once).
    pub fn new(
        ground: GroundPlane,
        params: ContactParams,
        points: impl IntoIterator<Item = (Part, Vec3)>,
    ) -> Self {
        let points: Vec<ContactPoint> = points
            .into_iter()
            .map(|(part, r)| ContactPoint {
                part,
                r,
                anchor: None,
            })
            .collect();
        let mut reach = [0.0f64; 2];
        for c in &points {
            let i = Self::slot(c.part);
            reach[i] = reach[i].max(c.r.norm());
        }
        Self {
            normal: ground.normal(),
            ground,
            params,
            points,
            reach,
        }
    }

    #[inline]
    fn slot(part: Part) -> usize {
        match part {
            Part::Tgp => 0,
            Part::Fp => 1,
        }
    }

    /// Whether `part` is so high above the ground that none of its points can touch.
    #[inline]
    fn clear(&self, kin: &Kinematics, part: Part) -> bool {
        self.ground.height(&kin.part(part).p, &self.normal) > self.reach[Self::slot(part)] + 1e-6
    }

    /// [`clear`](Self::clear) of each part, by its slot.
    #[inline]
    fn clear_parts(&self, kin: &Kinematics) -> [bool; 2] {
        [Part::Tgp, Part::Fp].map(|part| self.clear(kin, part))
    }

    /// The contact points.
    pub fn points(&self) -> &[ContactPoint] {
        &self.points
    }

    fn point_force(&self, kin: &Kinematics, c: &ContactPoint) -> Option<PointForce> {
        let b = kin.part(c.part);
        let p = b.point(&c.r);
        let d = self.ground.height(&p, &self.normal);
        if d >= 0.0 {
            return None;
        }
        let v = b.point_velocity(&c.r);
        let n = self.normal;
        let vn = n.dot(&v);
        let fn_ = (self.params.stiffness * (-d) - self.params.damping * vn).max(0.0);
        let vt = v - n * vn;
        let slip = match c.anchor {
            Some(a) => {
                let s = p - a;
                s - n * n.dot(&s)
            }
            None => Vec3::zeros(),
        };
        let mut ft =
            -(slip * self.params.tangential_stiffness) - vt * self.params.tangential_damping;
        let limit = self.params.friction * fn_;
        let mag = ft.norm();
        if mag > limit && mag > 0.0 {
            ft *= limit / mag;
        }
        Some(PointForce {
            force: n * fn_ + ft,
            world: p,
            normal_force: fn_,
        })
    }

    /// Adds the contact forces in `kin` to `wrenches`.
    pub fn add_forces(&self, kin: &Kinematics, wrenches: &mut Wrenches) {
        let clear = self.clear_parts(kin);
        for c in &self.points {
            if clear[Self::slot(c.part)] {
                continue;
            }
            if let Some(f) = self.point_force(kin, c) {
                wrenches.add_force_at(kin, c.part, &c.r, &f.force);
            }
        }
    }

    /// Total normal force and the number of points touching, in `kin`.
    pub fn load(&self, kin: &Kinematics) -> (f64, usize) {
        let clear = self.clear_parts(kin);
        self.points
            .iter()
            .filter(|c| !clear[Self::slot(c.part)])
            .filter_map(|c| self.point_force(kin, c))
            .fold((0.0, 0), |(f, n), pf| (f + pf.normal_force, n + 1))
    }

    /// After a step: sets new anchors where contact begins, drops them where it ends, and slides
    /// an anchor that the stick spring cannot hold (`k_t·|s| > μ·F_n`).
    pub fn update_anchors(&mut self, kin: &Kinematics) {
        let n = self.normal;
        let (kt, mu) = (self.params.tangential_stiffness, self.params.friction);
        // A part clear of the ground has no point in contact: no anchors (as each point's own
        // test would find, without computing it).
        let clear = self.clear_parts(kin);
        for i in 0..self.points.len() {
            let c = self.points[i];
            if clear[Self::slot(c.part)] {
                self.points[i].anchor = None;
                continue;
            }
            let b = kin.part(c.part);
            let p = b.point(&c.r);
            let d = self.ground.height(&p, &n);
            let foot = p - n * d;
            let new_anchor = if d >= 0.0 {
                None
            } else {
                match (c.anchor, self.point_force(kin, &c)) {
                    (Some(a), Some(f)) => {
                        let s = (p - a) - n * n.dot(&(p - a));
                        let hold = if kt > 0.0 {
                            mu * f.normal_force / kt
                        } else {
                            0.0
                        };
                        let len = s.norm();
                        if len > hold && len > 0.0 {
                            Some(foot - s * (hold / len))
                        } else {
                            Some(a)
                        }
                    }
                    _ => Some(foot),
                }
            };
            self.points[i].anchor = new_anchor;
        }
    }
}

/// Wind: a steady vector plus first-order Gauss–Markov gusts on each axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindParams {
    /// Mean wind, NED, m/s (the velocity of the air, so a north wind is −x).
    pub steady_ned: Vec3,
    /// Gust standard deviation per axis, m/s.
    pub gust_std: f64,
    /// Gust correlation time, s.
    pub gust_time: f64,
}

impl Default for WindParams {
    fn default() -> Self {
        Self {
            steady_ned: Vec3::zeros(),
            gust_std: 0.0,
            gust_time: 2.0,
        }
    }
}

impl WindParams {
    /// Wind of `speed` m/s blowing FROM the azimuth `from` (rad, clockwise from north), as
    /// meteorologists give it, with gusts of `gust_std`.
    pub fn from_direction(speed: f64, from: f64, gust_std: f64) -> Self {
        let (s, c) = from.sin_cos();
        Self {
            steady_ned: Vec3::new(-c * speed, -s * speed, 0.0),
            gust_std,
            gust_time: 2.0,
        }
    }
}

/// The wind's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Wind {
    params: WindParams,
    gust: Vec3,
    rng: Rng,
}

impl Wind {
    /// Wind with its own noise stream.
    pub fn new(params: WindParams, rng: Rng) -> Self {
        Self {
            params,
            gust: Vec3::zeros(),
            rng,
        }
    }

    /// Changes the wind's parameters (a gust, a front); the gust state carries on.
    pub fn set_params(&mut self, params: WindParams) {
        self.params = params;
    }

    /// The wind's parameters.
    pub fn params(&self) -> &WindParams {
        &self.params
    }

    /// Air velocity now, NED, m/s.
    pub fn velocity(&self) -> Vec3 {
        self.params.steady_ned + self.gust
    }

    /// Advances the gusts by `dt` (exact discretisation of the Gauss–Markov process).
    pub fn step(&mut self, dt: f64) {
        if self.params.gust_std <= 0.0 {
            return;
        }
        let a = (-dt / self.params.gust_time.max(1e-6)).exp();
        let s = self.params.gust_std * (1.0 - a * a).sqrt();
        for i in 0..3 {
            self.gust[i] = a * self.gust[i] + s * self.rng.normal();
        }
    }
}
