//! The mechanism's kinematics: the geometry derived from the config, every mass and force
//! point's position, Jacobian and J̇ v, and the mass matrix.

use super::config::RoverConfig;
use super::state::Pose;
use super::{IBETA, IOMEGA, ITHETA, IX, IZ, Mat7, NUM_DOF, NUM_WHEELS, Rover, Vec2, Vec7};

/// Geometry derived once from a [`RoverConfig`], in the rocker frame (origin at the rocker pivot,
/// axes along the world's when θ = 0) and the bogie frame (origin at the bogie pivot).
#[derive(Debug, Clone, Copy)]
pub(super) struct Geometry {
    /// Combined body + rocker: mass, centre of mass (rocker frame), pitch inertia about it.
    pub(super) main_mass: f64,
    pub(super) main_com_b: Vec2,
    pub(super) main_inertia: f64,
    pub(super) bogie_mass: f64,
    pub(super) bogie_inertia: f64,
    /// Bogie pivot in the rocker frame.
    pub(super) bogie_pivot_b: Vec2,
    /// Front axle in the rocker frame.
    pub(super) front_axle_b: Vec2,
    /// Middle and rear axles in the bogie frame.
    pub(super) middle_axle_g: Vec2,
    pub(super) rear_axle_g: Vec2,
}

impl Geometry {
    pub(super) fn new(c: &RoverConfig) -> Self {
        let h = c.rocker_pivot_height_m;
        let r = c.wheel.radius_m;
        let body = Vec2::new(c.body_com_x_m, c.body_com_height_m - h);
        let front_axle_b = Vec2::new(c.front_axle_x_m, r - h);
        let rocker = 0.5 * front_axle_b;
        let main_mass = c.body_mass_kg + c.rocker_mass_kg;
        let main_com_b = (c.body_mass_kg * body + c.rocker_mass_kg * rocker) / main_mass;
        let main_inertia = c.body_pitch_inertia_kg_m2
            + c.body_mass_kg * (body - main_com_b).norm_squared()
            + c.rocker_pitch_inertia_kg_m2
            + c.rocker_mass_kg * (rocker - main_com_b).norm_squared();
        let bogie_x = 0.5 * (c.middle_axle_x_m + c.rear_axle_x_m);
        let bogie_pivot_b = Vec2::new(bogie_x, c.bogie_pivot_height_m - h);
        let dz = r - c.bogie_pivot_height_m;
        Self {
            main_mass,
            main_com_b,
            main_inertia,
            bogie_mass: c.bogie_mass_kg,
            bogie_inertia: c.bogie_pitch_inertia_kg_m2,
            bogie_pivot_b,
            front_axle_b,
            middle_axle_g: Vec2::new(c.middle_axle_x_m - bogie_x, dz),
            rear_axle_g: Vec2::new(c.rear_axle_x_m - bogie_x, dz),
        }
    }
}

/// Position and velocity kinematics of one point of the mechanism.
#[derive(Debug, Clone, Copy)]
pub(super) struct PointKin {
    /// World position, m.
    pub(super) pos_w: Vec2,
    /// ∂p/∂θ and ∂p/∂β (∂p/∂x, ∂p/∂z are the unit vectors).
    pub(super) d_theta: Vec2,
    pub(super) d_beta: Vec2,
    /// J̇ v, m/s².
    pub(super) jdot_v: Vec2,
}

impl PointKin {
    /// The 2 × 7 Jacobian applied to a generalised velocity.
    pub(super) fn velocity(&self, v: &Vec7) -> Vec2 {
        Vec2::new(v[IX], v[IZ]) + self.d_theta * v[ITHETA] + self.d_beta * v[IBETA]
    }

    /// Adds Jᵀ f to a generalised force.
    pub(super) fn add_force(&self, f: Vec2, q: &mut Vec7) {
        q[IX] += f.x;
        q[IZ] += f.y;
        q[ITHETA] += self.d_theta.dot(&f);
        q[IBETA] += self.d_beta.dot(&f);
    }

    /// The Jacobian as a 7-vector row along direction `dir`: dirᵀ J.
    pub(super) fn row(&self, dir: Vec2) -> Vec7 {
        let mut row = Vec7::zeros();
        row[IX] = dir.x;
        row[IZ] = dir.y;
        row[ITHETA] = self.d_theta.dot(&dir);
        row[IBETA] = self.d_beta.dot(&dir);
        row
    }
}

/// The body's coordinates x, z, θ, β: the first four, on which every point's Jacobian row lives.
pub(super) const BODY: usize = 4;

const _: () = assert!(IX == 0 && IZ == 1 && ITHETA == 2 && IBETA == BODY - 1 && IOMEGA == BODY);

/// m += α x yᵀ where x and y vanish outside the body's coordinates and, if given, the spin
/// coordinate `spin`: the same products and sums as nalgebra's `ger(α, x, y, 1)` (m_ij + (α y_j)
/// x_i), so the same bits, without the updates that would add zeros (a contact's rows touch the
/// body and its own wheel's spin, a mass point's the body only).
#[inline(always)]
pub(super) fn ger_sparse(m: &mut Mat7, alpha: f64, x: &Vec7, y: &Vec7, spin: Option<usize>) {
    let columns = m.as_mut_slice();
    let mut update = |j: usize| {
        let val = alpha * y[j];
        let column = &mut columns[j * NUM_DOF..(j + 1) * NUM_DOF];
        for i in 0..BODY {
            column[i] += val * x[i];
        }
        if let Some(s) = spin {
            column[s] += val * x[s];
        }
    };
    for j in 0..BODY {
        update(j);
    }
    if let Some(s) = spin {
        update(s);
    }
}

pub(super) fn rot(angle: f64, p: Vec2) -> Vec2 {
    let (s, c) = angle.sin_cos();
    Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

/// d/dφ of R(φ)p: R(φ) rotated a further 90°.
pub(super) fn rot_d(angle: f64, p: Vec2) -> Vec2 {
    let r = rot(angle, p);
    Vec2::new(-r.y, r.x)
}

/// Kinematics of every point at one state.
#[derive(Debug, Clone, Copy)]
pub(super) struct Kinematics {
    pub(super) main_com: PointKin,
    pub(super) bogie_com: PointKin,
    pub(super) axles: [PointKin; NUM_WHEELS],
}

impl Rover {
    pub(super) fn axle_positions_at(&self, pose: &Pose) -> [[f64; 2]; NUM_WHEELS] {
        let k = self.kinematics(pose, &Vec7::zeros());
        [k.axles[0].pos_w, k.axles[1].pos_w, k.axles[2].pos_w].map(|p| [p.x, p.y])
    }

    /// Kinematics of every mass and force point at `pose` with velocity `v` (for J̇ v).
    pub(super) fn kinematics(&self, pose: &Pose, v: &Vec7) -> Kinematics {
        let g = &self.geometry;
        let p = Vec2::new(pose.x_m, pose.z_m);
        let (th, be) = (pose.pitch_rad, pose.bogie_rad);
        let (thd, bed) = (v[ITHETA], v[ITHETA] + v[IBETA]);
        let rocker_point = |a: Vec2| PointKin {
            pos_w: p + rot(th, a),
            d_theta: rot_d(th, a),
            d_beta: Vec2::zeros(),
            jdot_v: -thd * thd * rot(th, a),
        };
        let bogie_point = |c: Vec2| PointKin {
            pos_w: p + rot(th, g.bogie_pivot_b) + rot(th + be, c),
            d_theta: rot_d(th, g.bogie_pivot_b) + rot_d(th + be, c),
            d_beta: rot_d(th + be, c),
            jdot_v: -thd * thd * rot(th, g.bogie_pivot_b) - bed * bed * rot(th + be, c),
        };
        Kinematics {
            main_com: rocker_point(g.main_com_b),
            bogie_com: bogie_point(Vec2::zeros()),
            axles: [
                rocker_point(g.front_axle_b),
                bogie_point(g.middle_axle_g),
                bogie_point(g.rear_axle_g),
            ],
        }
    }

    pub(super) fn mass_matrix(&self, kin: &Kinematics) -> Mat7 {
        let c = &self.config;
        let geo = &self.geometry;
        let mut m = Mat7::zeros();
        let mut add_point = |p: &PointKin, mass: f64| {
            let rx = p.row(Vec2::new(1.0, 0.0));
            let rz = p.row(Vec2::new(0.0, 1.0));
            ger_sparse(&mut m, mass, &rx, &rx, None);
            ger_sparse(&mut m, mass, &rz, &rz, None);
        };
        add_point(&kin.main_com, geo.main_mass);
        add_point(&kin.bogie_com, geo.bogie_mass);
        for axle in &kin.axles {
            add_point(axle, c.wheel_mass_kg);
        }
        m[(ITHETA, ITHETA)] += geo.main_inertia + geo.bogie_inertia;
        m[(ITHETA, IBETA)] += geo.bogie_inertia;
        m[(IBETA, ITHETA)] += geo.bogie_inertia;
        m[(IBETA, IBETA)] += geo.bogie_inertia;
        for i in 0..NUM_WHEELS {
            m[(IOMEGA + i, IOMEGA + i)] += c.wheel_spin_inertia_kg_m2;
        }
        m
    }
}
