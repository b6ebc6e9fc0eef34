//! Terrain profiles, soil patches, config validation and wheel–terrain contact (docs/physics.md, “Terrain”).
//!
//! Expected values are hand derivations from the geometry of a circle against lines and vertices;
//! each test says which.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use bekker_env_core::SoilPreset;
use bekker_env_core::soil::SoilSpec;
use bekker_env_core::terrain::{
    MAX_CONTACTS, SoilPatch, Terrain, TerrainConfig, TerrainFamily, WheelContact,
};
use proptest::prelude::*;

const R: f64 = 0.15;
const TOL: f64 = 1e-12;

fn build(profile: TerrainFamily) -> Terrain {
    TerrainConfig {
        profile,
        ..TerrainConfig::default()
    }
    .build(7)
    .unwrap()
}

fn contacts(t: &Terrain, cx: f64, cz: f64, r: f64) -> Vec<WheelContact> {
    let mut out = [WheelContact::default(); MAX_CONTACTS];
    let n = t.wheel_contacts(cx, cz, r, &mut out);
    assert!(n <= MAX_CONTACTS);
    for unused in &out[n..] {
        assert_eq!(*unused, WheelContact::default());
    }
    out[..n].to_vec()
}

fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, want {want} (tol {tol})"
    );
}

fn assert_vec(got: [f64; 2], want: [f64; 2], tol: f64, what: &str) {
    assert_close(got[0], want[0], tol, &format!("{what}.x"));
    assert_close(got[1], want[1], tol, &format!("{what}.z"));
}

fn err_of(cfg: &TerrainConfig) -> String {
    cfg.build(0).unwrap_err().to_string()
}

// ---------------------------------------------------------------------------------------------
// flat

/// Circle at height cz over z = 0: the closest point is straight below, distance cz, so the
/// penetration is r − cz, the normal (0, 1) and the tangent (1, 0). Checked on the polyline, on a
/// vertex and far out on both extensions.
#[test]
fn flat_contact_is_straight_below() {
    let t = Terrain::flat();
    for cx in [-50.0, 0.0, 0.3, 1.0, 1e5] {
        let c = contacts(&t, cx, 0.14, R);
        assert_eq!(c.len(), 1, "cx = {cx}: {c:?}");
        assert_close(c[0].penetration_m, R - 0.14, TOL, "penetration");
        assert_vec(c[0].normal_w, [0.0, 1.0], TOL, "normal");
        assert_vec(c[0].tangent_w, [1.0, 0.0], TOL, "tangent");
        // Far out on an extension the point is computed from a long segment: relative rounding.
        assert_vec(c[0].point_w, [cx, 0.0], TOL * cx.abs().max(1.0), "point");
        assert_eq!(c[0].soil_index, 0);
        assert_eq!(t.height(cx), 0.0);
        assert_eq!(t.slope_angle(cx), 0.0);
    }
    // Just out of reach, and exactly touching (distance = r is not a contact).
    assert!(contacts(&t, 0.3, 0.1500001, R).is_empty());
    assert!(contacts(&t, 0.3, R, R).is_empty());
    assert_eq!(t.soils(), &[SoilPreset::LunarNominal.params()]);
}

#[test]
fn flat_from_config_equals_terrain_flat() {
    let t = TerrainConfig::default().build(3).unwrap();
    assert_eq!(t.vertices(), Terrain::flat().vertices());
    assert_eq!(t.soils(), Terrain::flat().soils());
}

/// A centre below the surface (the wheel sank by more than r) gives one contact with
/// penetration r at the closest surface point, normal the surface's outward normal.
#[test]
fn centre_below_the_surface_gives_penetration_r() {
    let c = contacts(&Terrain::flat(), 0.4, -0.05, R);
    assert_eq!(c.len(), 1);
    assert_close(c[0].penetration_m, R, TOL, "penetration");
    assert_vec(c[0].normal_w, [0.0, 1.0], TOL, "normal");
    assert_vec(c[0].point_w, [0.4, 0.0], TOL, "point");

    // 1 mm inside the near wall of a vertical-walled ditch (wall at x = 1, 0.2 deep), 0.1 m below
    // the top: the closest surface is the wall, whose outward normal is +x.
    let t = build(vertical_ditch());
    let c = contacts(&t, 0.999, -0.1, R);
    assert_eq!(c.len(), 1);
    assert_close(c[0].penetration_m, R, TOL, "penetration");
    assert_vec(c[0].normal_w, [1.0, 0.0], TOL, "normal");
    assert_vec(c[0].point_w, [1.0, -0.1], TOL, "point");
}

#[test]
fn invalid_wheel_arguments_give_no_contact() {
    let t = Terrain::flat();
    for (cx, cz, r) in [
        (f64::NAN, 0.1, R),
        (0.0, f64::NAN, R),
        (0.0, 0.1, f64::NAN),
        (0.0, 0.1, 0.0),
        (0.0, 0.1, -R),
        (f64::INFINITY, 0.1, R),
    ] {
        assert!(contacts(&t, cx, cz, r).is_empty(), "({cx}, {cz}, {r})");
    }
    assert!(t.height(f64::NAN).is_nan());
    assert_eq!(t.height(f64::INFINITY), 0.0);
}

// ---------------------------------------------------------------------------------------------
// slope

fn slope(run_in_m: f64, angle_deg: f64) -> Terrain {
    build(TerrainFamily::Slope {
        run_in_m,
        angle_deg,
    })
}

/// h = 0 before the run-in and (x − run_in) tan α after; the slope angle is 0 then α.
#[test]
fn slope_height_and_angle_on_both_sides_of_the_run_in() {
    for angle_deg in [8.0, -12.0] {
        let t = slope(1.0, angle_deg);
        let a = f64::to_radians(angle_deg);
        for x in [-3.0, 0.0, 0.5, 0.999] {
            assert_eq!(t.height(x), 0.0, "x = {x}");
            assert_eq!(t.slope_angle(x), 0.0, "x = {x}");
        }
        for x in [1.0, 1.001, 3.0, 100.0] {
            assert_close(t.height(x), (x - 1.0) * a.tan(), 1e-12, "height");
            assert_close(t.slope_angle(x), a, 1e-12, "slope angle");
        }
    }
}

/// On the incline z = (x − 1) tan α the distance from c to the line is
/// |cz − (cx − 1) tan α| cos α, the normal is (−sin α, cos α) and the tangent (cos α, sin α).
#[test]
fn slope_contact_is_along_the_incline_normal() {
    for angle_deg in [8.0, -12.0, 30.0] {
        let t = slope(1.0, angle_deg);
        let a = f64::to_radians(angle_deg);
        let (cx, cz) = (3.0, 2.0 * a.tan() + 0.13);
        let distance = (cz - (cx - 1.0) * a.tan()).abs() * a.cos();
        let c = contacts(&t, cx, cz, R);
        assert_eq!(c.len(), 1, "{angle_deg}°: {c:?}");
        assert_close(c[0].penetration_m, R - distance, 1e-12, "penetration");
        assert_vec(c[0].normal_w, [-a.sin(), a.cos()], 1e-12, "normal");
        assert_vec(c[0].tangent_w, [a.cos(), a.sin()], 1e-12, "tangent");
        // The foot of the perpendicular: c − distance · n.
        assert_vec(
            c[0].point_w,
            [cx + distance * a.sin(), cz - distance * a.cos()],
            1e-12,
            "point",
        );
    }
}

/// Astride the 8° concave kink at the run-in both the flat and the incline are within reach,
/// but their normals differ by only 8° (< 20°): one contact, the deeper. Centre (1, 0.14): the
/// flat is 0.14 away, the incline 0.14 cos 8° (closer), so the contact is on the incline.
#[test]
fn gentle_concave_kink_is_one_contact() {
    let t = slope(1.0, 8.0);
    let a = 8f64.to_radians();
    let c = contacts(&t, 1.0, 0.14, R);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_close(c[0].penetration_m, R - 0.14 * a.cos(), 1e-12, "penetration");
    assert_vec(c[0].normal_w, [-a.sin(), a.cos()], 1e-12, "normal");
}

// ---------------------------------------------------------------------------------------------
// step

#[test]
fn step_heights_and_the_face_against_a_wheel() {
    // A 0.1 m step at x = 1 with a 45° face: up from 1.0 to 1.1, level at 0.1 beyond.
    let t = build(TerrainFamily::Step {
        start_m: 1.0,
        height_m: 0.1,
        face_angle_deg: 45.0,
        rigid: false,
    });
    for (x, h) in [(0.0, 0.0), (1.0, 0.0), (1.05, 0.05), (1.1, 0.1), (5.0, 0.1)] {
        assert_close(t.height(x), h, 1e-12, &format!("h({x})"));
    }
    assert_close(t.slope_angle(1.05), 45f64.to_radians(), 1e-12, "face");
    // A wheel at the foot of the face, centred on level ground: the face pushes it back along
    // the face's normal (−sin 45°, cos 45°).
    let c = contacts(&t, 0.95, R - 0.005, R);
    assert!(
        c.iter()
            .any(|k| (k.normal_w[0] + 45f64.to_radians().sin()).abs() < 1e-9)
    );
    // Down steps and vertical faces are steps too; a zero height is level ground.
    let down = build(TerrainFamily::Step {
        start_m: 1.0,
        height_m: -0.05,
        face_angle_deg: 90.0,
        rigid: false,
    });
    assert_eq!(down.height(0.999_999), 0.0);
    assert_eq!(down.height(1.0), -0.05);
    let none = build(TerrainFamily::Step {
        start_m: 1.0,
        height_m: 0.0,
        face_angle_deg: 30.0,
        rigid: false,
    });
    assert_eq!(none.height(3.0), 0.0);
    // Out-of-range fields are named.
    let bad = TerrainFamily::Step {
        start_m: 1.0,
        height_m: 0.1,
        face_angle_deg: 0.0,
        rigid: false,
    };
    let err = bad
        .validate("terrain.profile", 0.005)
        .unwrap_err()
        .to_string();
    assert!(err.contains("terrain.profile.face_angle_deg"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// ditch

/// Vertical walls at x = 1 and x = 2, bottom at z = −0.2.
fn vertical_ditch() -> TerrainFamily {
    TerrainFamily::Ditch {
        start_m: 1.0,
        depth_m: 0.2,
        top_width_m: 1.0,
        wall_angle_deg: 90.0,
    }
}

#[test]
fn ditch_heights() {
    // 45° walls, 0.3 deep, 1 m top width: bottom from x = 1.3 to 1.7.
    let t = build(TerrainFamily::Ditch {
        start_m: 1.0,
        depth_m: 0.3,
        top_width_m: 1.0,
        wall_angle_deg: 45.0,
    });
    let expect = [
        (0.5, 0.0),
        (1.0, 0.0),
        (1.1, -0.1),
        (1.3, -0.3),
        (1.5, -0.3),
        (1.8, -0.2),
        (2.0, 0.0),
        (3.0, 0.0),
    ];
    for (x, h) in expect {
        assert_close(t.height(x), h, 1e-12, &format!("h({x})"));
    }
    assert_close(t.slope_angle(1.1), -45f64.to_radians(), 1e-12, "near wall");
    assert_close(t.slope_angle(1.8), 45f64.to_radians(), 1e-12, "far wall");
    // Vertical walls: right-continuous height, bottom from the near wall to just before the far.
    let t = build(vertical_ditch());
    assert_eq!(t.height(0.999_999), 0.0);
    assert_eq!(t.height(1.0), -0.2);
    assert_eq!(t.height(1.999_999), -0.2);
    assert_eq!(t.height(2.0), 0.0);
}

/// Centred over the bottom, 0.45 m from either wall (> r): one contact, normal (0, 1),
/// penetration r − (cz − bottom) = 0.15 − 0.14.
#[test]
fn ditch_bottom_far_from_the_walls_is_one_flat_contact() {
    let t = build(vertical_ditch());
    let c = contacts(&t, 1.5, -0.2 + 0.14, R);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_close(c[0].penetration_m, 0.01, 1e-12, "penetration");
    assert_vec(c[0].normal_w, [0.0, 1.0], TOL, "normal");
    assert_vec(c[0].point_w, [1.5, -0.2], 1e-12, "point");
}

/// Pressed into the corner of the far vertical wall (x = 2): centre (2 − r + 0.02, −0.2 + r −
/// 0.01). The wall is 0.13 away horizontally (penetration 0.02, normal (−1, 0): the far wall
/// pushes back towards −x; tangent (0, 1)), the bottom 0.14 away vertically (penetration 0.01,
/// normal (0, 1)). Deepest first. Mirrored at the near wall (x = 1) the wall normal is (+1, 0).
#[test]
fn wheel_in_a_vertical_wall_corner_touches_bottom_and_wall() {
    let t = build(vertical_ditch());
    let (cx, cz) = (2.0 - R + 0.02, -0.2 + R - 0.01);
    let c = contacts(&t, cx, cz, R);
    assert_eq!(c.len(), 2, "{c:?}");
    assert_close(c[0].penetration_m, 0.02, 1e-12, "wall penetration");
    assert_vec(c[0].normal_w, [-1.0, 0.0], TOL, "wall normal");
    assert_vec(c[0].tangent_w, [0.0, 1.0], TOL, "wall tangent");
    assert_vec(c[0].point_w, [2.0, cz], 1e-12, "wall point");
    assert_close(c[1].penetration_m, 0.01, 1e-12, "bottom penetration");
    assert_vec(c[1].normal_w, [0.0, 1.0], TOL, "bottom normal");
    assert_vec(c[1].point_w, [cx, -0.2], 1e-12, "bottom point");

    let c = contacts(&t, 1.0 + R - 0.02, cz, R);
    assert_eq!(c.len(), 2, "{c:?}");
    assert_vec(c[0].normal_w, [1.0, 0.0], TOL, "near wall normal");
    assert_vec(c[0].tangent_w, [0.0, -1.0], TOL, "near wall tangent");
    assert_vec(c[1].normal_w, [0.0, 1.0], TOL, "bottom normal");
}

/// In the bottom corner of a ditch with gentle 25° walls (far wall foot at xf = 1.8 for 0.1 m
/// depth and 1 m top width): the centre with the bottom 0.14 below it and the wall line 0.13
/// away satisfies cz = −0.1 + 0.14 and (c − foot) · (−sin α, cos α) = 0.13, so
/// cx = xf + (0.14 cos α − 0.13) / sin α. The two feet are only about 0.4 r apart along the
/// profile but their normals differ by 25°: two contacts (wall 0.02 deep, then bottom 0.01).
#[test]
fn wheel_in_a_gentle_ditch_corner_touches_bottom_and_wall() {
    let a = 25f64.to_radians();
    let t = build(TerrainFamily::Ditch {
        start_m: 1.0,
        depth_m: 0.1,
        top_width_m: 1.0,
        wall_angle_deg: 25.0,
    });
    let foot_x = 2.0 - 0.1 / a.tan();
    let (cx, cz) = (foot_x + (0.14 * a.cos() - 0.13) / a.sin(), -0.1 + 0.14);
    let c = contacts(&t, cx, cz, R);
    assert_eq!(c.len(), 2, "{c:?}");
    assert_close(c[0].penetration_m, 0.02, 1e-12, "wall penetration");
    assert_vec(c[0].normal_w, [-a.sin(), a.cos()], 1e-12, "wall normal");
    assert_close(c[1].penetration_m, 0.01, 1e-12, "bottom penetration");
    assert_vec(c[1].normal_w, [0.0, 1.0], TOL, "bottom normal");
}

/// Over the convex top edge (1, 0) of a 45° ditch, centre (1.05, 0.12): the surface left of the
/// edge is closest at the edge (its foot x = 1.05 is past it), the wall below too (the centre is
/// above the wall's normal through the edge), so the contact is the vertex: distance
/// √(0.05² + 0.12²) = 0.13 (a 5-12-13 triangle), penetration 0.02, normal (5, 12)/13.
/// Mirrored at the far edge (2, 0) the normal is (−5, 12)/13.
#[test]
fn wheel_over_the_ditch_edge_gets_the_vertex_normal() {
    let t = build(TerrainFamily::Ditch {
        start_m: 1.0,
        depth_m: 0.3,
        top_width_m: 1.0,
        wall_angle_deg: 45.0,
    });
    let c = contacts(&t, 1.05, 0.12, R);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_close(c[0].penetration_m, 0.02, 1e-12, "penetration");
    assert_vec(c[0].normal_w, [5.0 / 13.0, 12.0 / 13.0], 1e-12, "normal");
    assert_vec(c[0].tangent_w, [12.0 / 13.0, -5.0 / 13.0], 1e-12, "tangent");
    assert_vec(c[0].point_w, [1.0, 0.0], TOL, "point");

    let c = contacts(&t, 1.95, 0.12, R);
    assert_eq!(c.len(), 1, "{c:?}");
    assert_vec(c[0].normal_w, [-5.0 / 13.0, 12.0 / 13.0], 1e-12, "normal");
    assert_vec(c[0].point_w, [2.0, 0.0], TOL, "point");
}

#[test]
fn ditch_with_negative_bottom_width_names_the_field() {
    // 2 · 0.2 / tan 45° = 0.4 > 0.3.
    let cfg = TerrainConfig {
        profile: TerrainFamily::Ditch {
            start_m: 1.0,
            depth_m: 0.2,
            top_width_m: 0.3,
            wall_angle_deg: 45.0,
        },
        ..TerrainConfig::default()
    };
    let err = err_of(&cfg);
    assert!(err.contains("`terrain.profile.top_width_m`"), "{err}");
    assert!(err.contains("bottom width"), "{err}");

    let cfg = TerrainConfig {
        profile: TerrainFamily::Ditch {
            start_m: 1.0,
            depth_m: 0.2,
            top_width_m: 0.3,
            wall_angle_deg: 95.0,
        },
        ..TerrainConfig::default()
    };
    let err = err_of(&cfg);
    assert!(err.contains("`terrain.profile.wall_angle_deg`"), "{err}");
    assert!(err.contains("(0, 90]"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// profile

fn profile(points: Vec<[f64; 2]>) -> TerrainConfig {
    TerrainConfig {
        profile: TerrainFamily::Profile { points },
        ..TerrainConfig::default()
    }
}

#[test]
fn profile_interpolates_linearly_and_extends_flat() {
    let t = profile(vec![[0.0, 0.0], [1.0, 0.5], [3.0, -0.5]])
        .build(0)
        .unwrap();
    for (x, h) in [
        (-1.0, 0.0),
        (0.5, 0.25),
        (1.0, 0.5),
        (2.0, 0.0),
        (3.0, -0.5),
        (9.0, -0.5),
    ] {
        assert_close(t.height(x), h, 1e-12, &format!("h({x})"));
    }
    assert_close(t.slope_angle(0.5), 0.5f64.atan(), 1e-12, "slope up");
    assert_close(t.slope_angle(2.0), (-0.5f64).atan(), 1e-12, "slope down");
    assert_eq!(t.slope_angle(5.0), 0.0);
    assert_close(t.max_height(-1.0, 2.0), 0.5, 0.0, "max height");
    assert_close(t.max_height(2.0, 5.0), 0.0, 0.0, "max height");
}

#[test]
fn profile_validation_names_the_point() {
    let err = err_of(&profile(vec![
        [0.0, 0.0],
        [1.0, 0.0],
        [2.0, 0.0],
        [2.0, 1.0],
    ]));
    assert!(err.contains("`terrain.profile.points[3]`"), "{err}");
    assert!(err.contains("strictly increasing"), "{err}");

    let err = err_of(&profile(vec![[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]]));
    assert!(err.contains("`terrain.profile.points[2]`"), "{err}");

    let err = err_of(&profile(vec![[0.0, 0.0]]));
    assert!(err.contains("`terrain.profile.points`"), "{err}");
    assert!(err.contains("at least 2"), "{err}");
    let err = err_of(&profile(vec![]));
    assert!(err.contains("`terrain.profile.points`"), "{err}");

    let err = err_of(&profile(vec![[0.0, 0.0], [1.0, f64::NAN], [2.0, 0.0]]));
    assert!(err.contains("`terrain.profile.points[1]`"), "{err}");
    assert!(err.contains("finite"), "{err}");
    let err = err_of(&profile(vec![[f64::INFINITY, 0.0], [1.0, 0.0]]));
    assert!(err.contains("`terrain.profile.points[0]`"), "{err}");
}

/// A smooth valley h = x²/2 (radius of curvature 1 m at the bottom, far larger than the wheel's
/// 0.15 m) sampled every 5 mm: each segment near the bottom has a perpendicular foot, but they are
/// one contact region. Resting at the bottom, the one contact is close to straight down.
#[test]
fn sampled_smooth_valley_and_bump_are_one_contact() {
    let valley: Vec<[f64; 2]> = (-200..=200)
        .map(|i| {
            let x = i as f64 * 0.005;
            [x, 0.5 * x * x]
        })
        .collect();
    let bump: Vec<[f64; 2]> = valley.iter().map(|p| [p[0], -p[1]]).collect();
    for (name, points) in [("valley", valley), ("bump", bump)] {
        let t = profile(points).build(0).unwrap();
        let mut x = -0.3;
        while x <= 0.3 {
            let cz = t.height(x) + 0.14;
            let c = contacts(&t, x, cz, R);
            assert_eq!(c.len(), 1, "{name} at x = {x}: {c:?}");
            x += 0.0123;
        }
        // The vertex at x = 0 joins segments of slope ±0.0025; the foot lies on one of them.
        let c = contacts(&t, 0.0, 0.14, R);
        assert_close(c[0].normal_w[0], 0.0, 0.0026, "normal x at the bottom");
        assert_close(c[0].penetration_m, 0.01, 1e-4, "penetration at the bottom");
    }
}

/// A V-notch (two 60° walls meeting 0.3 m down) too narrow for the wheel to reach the bottom:
/// the wheel touches both walls. A centre over the notch at height cz is (cz + 0.3) cos 60° from
/// each wall line; at cz = −0.02 that is 0.14 (penetration 0.01), with the feet 0.28 sin 60° =
/// 0.24 m up the 0.35 m walls (inside them). By symmetry the normals are (±sin 60°, cos 60°).
#[test]
fn wheel_in_a_v_notch_touches_both_walls() {
    let (depth_m, angle) = (0.3, 60f64.to_radians());
    let run_m = depth_m / angle.tan();
    let t = build(TerrainFamily::Ditch {
        start_m: -run_m,
        depth_m,
        top_width_m: 2.0 * run_m,
        wall_angle_deg: 60.0,
    });
    let cz = -0.02;
    let distance = (cz + depth_m) * angle.cos();
    let c = contacts(&t, 0.0, cz, R);
    assert_eq!(c.len(), 2, "{c:?}");
    for k in &c {
        assert_close(k.penetration_m, R - distance, 1e-12, "penetration");
        assert_close(k.normal_w[0].abs(), angle.sin(), 1e-12, "normal x");
        assert_close(k.normal_w[1], angle.cos(), 1e-12, "normal z");
    }
    assert!(c[0].normal_w[0] * c[1].normal_w[0] < 0.0);
}

// ---------------------------------------------------------------------------------------------
// rough

fn rough(amplitude_m: f64, rocks_per_m: f64, flat_start_m: f64, length_m: f64) -> TerrainConfig {
    TerrainConfig {
        profile: TerrainFamily::Rough {
            amplitude_m,
            wavelength_m: 0.5,
            rocks_per_m,
            rock_height_m: 0.04,
            rigid_rock_fraction: 0.0,
            flat_start_m,
            length_m,
        },
        ..TerrainConfig::default()
    }
}

#[test]
fn rough_is_reproducible_by_seed() {
    let cfg = rough(0.02, 0.5, 1.0, 20.0);
    let a = cfg.build(11).unwrap();
    let b = cfg.build(11).unwrap();
    let c = cfg.build(12).unwrap();
    assert_eq!(a.vertices(), b.vertices());
    assert_eq!(a.vertices().len(), c.vertices().len());
    let max_diff = a
        .vertices()
        .iter()
        .zip(c.vertices())
        .map(|(p, q)| (p[1] - q[1]).abs())
        .fold(0.0, f64::max);
    assert!(
        max_diff > 0.01,
        "seeds 11 and 12 differ by only {max_diff} m"
    );
}

/// The sinusoids are scaled to RMS = amplitude (√(Σ A²/2)); over 200 m, with the longest
/// component 2 m, the sampled RMS should be close (allowed 30%).
#[test]
fn rough_rms_matches_the_amplitude() {
    for seed in 0..4 {
        let t = rough(0.02, 0.0, 1.0, 200.0).build(seed).unwrap();
        // Skip the fade-in/out ramps (one wavelength each).
        let samples: Vec<f64> = t
            .vertices()
            .iter()
            .filter(|v| v[0] > 1.5 && v[0] < 199.5)
            .map(|v| v[1])
            .collect();
        let rms = (samples.iter().map(|h| h * h).sum::<f64>() / samples.len() as f64).sqrt();
        assert!((rms - 0.02).abs() < 0.3 * 0.02, "seed {seed}: RMS {rms} m");
    }
}

#[test]
fn rough_is_flat_before_flat_start_and_after_length() {
    // Ends that are not multiples of the 5 mm resolution get exact vertices of their own.
    let (flat_start_m, length_m) = (2.5031, 10.0017);
    let t = rough(0.03, 2.0, flat_start_m, length_m).build(5).unwrap();
    let mut x = -3.0;
    while x < flat_start_m {
        assert_eq!(t.height(x), 0.0, "x = {x}");
        x += 0.001;
    }
    for x in [flat_start_m, length_m, 10.5, 1e4] {
        assert_eq!(t.height(x), 0.0, "x = {x}");
    }
    assert!(t.max_height(flat_start_m, length_m) > 0.0);
    assert_eq!(t.vertices()[0], [flat_start_m, 0.0]);
    assert_eq!(t.vertices()[t.vertices().len() - 1], [length_m, 0.0]);
}

/// Rocks only (no roughness): every rock is at most `rock_height_m` high, lies inside
/// [flat_start, length], and at 2 rocks/m over 40 m there are some.
#[test]
fn rocks_stay_below_their_height_limit() {
    let t = rough(0.0, 2.0, 1.0, 40.0).build(9).unwrap();
    let max = t.max_height(-1.0, 50.0);
    assert!(max > 0.01 && max <= 0.04 + 1e-15, "max rock {max}");
    assert!(t.vertices().iter().all(|v| v[1] >= 0.0));
}

#[test]
fn rough_validation_names_the_field() {
    let mut cfg = rough(0.02, 0.0, 1.0, 20.0);
    cfg.resolution_m = 0.05; // 16 × 0.05 = 0.8 > 0.5
    let err = err_of(&cfg);
    assert!(err.contains("`terrain.profile.wavelength_m`"), "{err}");
    let err = err_of(&rough(0.02, 0.0, 25.0, 20.0));
    assert!(err.contains("`terrain.profile.flat_start_m`"), "{err}");
    let err = err_of(&rough(-0.01, 0.0, 1.0, 20.0));
    assert!(err.contains("`terrain.profile.amplitude_m`"), "{err}");
    let err = err_of(&rough(0.02, 0.0, 1.0, 1e6));
    assert!(err.contains("`terrain.profile.length_m`"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// soil patches and config parsing

#[test]
fn soil_patches_switch_at_their_bounds_and_apply_overrides() {
    let cfg = TerrainConfig::from_json(
        r#"{
            "patches": [
                {"x_start_m": 2.0, "x_end_m": 3.0, "soil": {"preset": "regolith-simulant"}},
                {"x_start_m": 2.5, "x_end_m": 2.7, "soil": {"cohesion_pa": 999}}
            ]
        }"#,
    )
    .unwrap();
    let t = cfg.build(0).unwrap();
    assert_eq!(t.soils().len(), 3);
    assert_eq!(t.soils()[0], SoilPreset::LunarNominal.params());
    assert_eq!(t.soils()[1], SoilPreset::RegolithSimulant.params());
    assert_eq!(t.soils()[2].cohesion_pa, 999.0);
    assert_eq!(t.soils()[2].k_phi, SoilPreset::LunarNominal.params().k_phi);
    // [x_start, x_end): the later patch wins where they overlap.
    for (x, want) in [
        (1.999, 0),
        (2.0, 1),
        (2.499, 1),
        (2.5, 2),
        (2.699, 2),
        (2.7, 1),
        (2.999, 1),
        (3.0, 0),
    ] {
        assert_eq!(t.soil_index(x), want, "x = {x}");
    }
    let c = contacts(&t, 2.6, 0.14, R);
    assert_eq!(c[0].soil_index, 2);
}

#[test]
fn bad_patches_name_the_field() {
    let mut cfg = TerrainConfig {
        patches: vec![SoilPatch {
            x_start_m: 3.0,
            x_end_m: 2.0,
            soil: SoilSpec::default(),
        }],
        ..TerrainConfig::default()
    };
    let err = err_of(&cfg);
    assert!(err.contains("`terrain.patches[0].x_end_m`"), "{err}");
    cfg.patches[0].x_end_m = 4.0;
    cfg.patches[0].soil.friction_angle_deg = Some(95.0);
    let err = err_of(&cfg);
    assert!(
        err.contains("`terrain.patches[0].soil.friction_angle_deg`"),
        "{err}"
    );
}

#[test]
fn json_defaults_and_round_trip() {
    let cfg = TerrainConfig::from_json("{}").unwrap();
    assert_eq!(cfg, TerrainConfig::default());
    assert_eq!(cfg.resolution_m, 0.005);
    let cfg = TerrainConfig::from_json(r#"{"profile": {"family": "slope"}}"#).unwrap();
    assert_eq!(
        cfg.profile,
        TerrainFamily::Slope {
            run_in_m: 1.0,
            angle_deg: 8.0
        }
    );
    let cfg =
        TerrainConfig::from_json(r#"{"profile": {"family": "ditch", "depth_m": 0.08}}"#).unwrap();
    assert_eq!(
        cfg.profile,
        TerrainFamily::Ditch {
            start_m: 1.5,
            depth_m: 0.08,
            top_width_m: 0.5,
            wall_angle_deg: 45.0
        }
    );
    cfg.build(0).unwrap();
    let cfg = TerrainConfig::from_json(r#"{"profile": {"family": "rough"}}"#).unwrap();
    cfg.build(0).unwrap();
    // Every family, with non-default values, survives serialising and parsing back.
    let families = [
        TerrainFamily::Flat {},
        TerrainFamily::Slope {
            run_in_m: 0.5,
            angle_deg: -3.0,
        },
        TerrainFamily::Ditch {
            start_m: 2.0,
            depth_m: 0.05,
            top_width_m: 0.4,
            wall_angle_deg: 90.0,
        },
        TerrainFamily::Rough {
            amplitude_m: 0.01,
            wavelength_m: 0.3,
            rocks_per_m: 1.0,
            rock_height_m: 0.02,
            rigid_rock_fraction: 0.0,
            flat_start_m: 2.0,
            length_m: 12.0,
        },
        TerrainFamily::Profile {
            points: vec![[0.0, 0.0], [1.0, 0.25]],
        },
    ];
    for profile in families {
        let cfg = TerrainConfig {
            profile,
            resolution_m: 0.01,
            ..TerrainConfig::default()
        };
        let text = serde_json::to_string(&cfg).unwrap();
        let family = format!(r#""family":"{}""#, cfg.profile.name());
        assert!(text.contains(&family), "{text}");
        assert_eq!(TerrainConfig::from_json(&text).unwrap(), cfg, "{text}");
    }
}

#[test]
fn unknown_json_fields_are_rejected() {
    for (text, field) in [
        (r#"{"resolution": 0.01}"#, "resolution"),
        (r#"{"profile": {"family": "slope", "angle": 8}}"#, "angle"),
        (
            r#"{"profile": {"family": "flat", "angle_deg": 8}}"#,
            "angle_deg",
        ),
        (
            r#"{"profile": {"family": "ditch", "width_m": 0.5}}"#,
            "width_m",
        ),
        (
            r#"{"patches": [{"x_start_m": 0, "x_end_m": 1, "preset": "regolith-simulant"}]}"#,
            "preset",
        ),
        (
            r#"{"soil": {"preset": "lunar-nominal", "cohesion": 1}}"#,
            "cohesion",
        ),
    ] {
        let err = TerrainConfig::from_json(text).unwrap_err().to_string();
        assert!(
            err.contains(&format!("unknown field `{field}`")),
            "{text}: {err}"
        );
    }
    let err = TerrainConfig::from_json(r#"{"profile": {"family": "bumpy"}}"#)
        .unwrap_err()
        .to_string();
    assert!(err.contains("bumpy"), "{err}");
}

#[test]
fn terrain_is_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Terrain>();
    assert_send_sync::<std::sync::Arc<Terrain>>();
}

// ---------------------------------------------------------------------------------------------
// properties

fn family() -> impl Strategy<Value = TerrainFamily> {
    prop_oneof![
        Just(TerrainFamily::Flat {}),
        (-2.0f64..2.0, -40.0f64..40.0).prop_map(|(run_in_m, angle_deg)| TerrainFamily::Slope {
            run_in_m,
            angle_deg
        }),
        (-1.0f64..1.0, 0.02f64..0.5, 0.0f64..1.5, 10.0f64..=90.0).prop_map(
            |(start_m, depth_m, bottom_m, wall_angle_deg)| {
                let run = if wall_angle_deg >= 90.0 {
                    0.0
                } else {
                    depth_m / wall_angle_deg.to_radians().tan()
                };
                TerrainFamily::Ditch {
                    start_m,
                    depth_m,
                    top_width_m: bottom_m + 2.0 * run + 1e-9,
                    wall_angle_deg,
                }
            }
        ),
        (
            0.0f64..0.05,
            0.1f64..1.0,
            0.0f64..3.0,
            0.0f64..0.1,
            0.0f64..1.0
        )
            .prop_map(
                |(amplitude_m, wavelength_m, rocks_per_m, rock_height_m, flat_start_m)| {
                    TerrainFamily::Rough {
                        amplitude_m,
                        wavelength_m,
                        rocks_per_m,
                        rock_height_m,
                        rigid_rock_fraction: 0.0,
                        flat_start_m,
                        length_m: 6.0,
                    }
                }
            ),
        prop::collection::vec((0.005f64..0.5, -0.3f64..0.3), 2..30).prop_map(|steps| {
            let mut x = -1.0;
            let points = steps
                .into_iter()
                .map(|(dx, h)| {
                    x += dx;
                    [x, h]
                })
                .collect();
            TerrainFamily::Profile { points }
        }),
    ]
}

fn terrain() -> impl Strategy<Value = Terrain> {
    (family(), any::<u64>()).prop_map(|(profile, seed)| {
        TerrainConfig {
            profile,
            ..TerrainConfig::default()
        }
        .build(seed)
        .unwrap()
    })
}

/// Distance from `c` to the whole profile, brute force over every segment plus the extensions
/// (sampled as long segments to the far left and right).
fn brute_force_distance(t: &Terrain, c: [f64; 2]) -> f64 {
    let v = t.vertices();
    let first = v[0];
    let last = v[v.len() - 1];
    let far_left = [first[0] - 100.0, t.height(first[0] - 100.0)];
    let far_right = [last[0] + 100.0, t.height(last[0] + 100.0)];
    let mut points = vec![far_left];
    points.extend_from_slice(v);
    points.push(far_right);
    points
        .windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let d = [b[0] - a[0], b[1] - a[1]];
            let len2 = d[0] * d[0] + d[1] * d[1];
            let s = (((c[0] - a[0]) * d[0] + (c[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0);
            (c[0] - a[0] - s * d[0]).hypot(c[1] - a[1] - s * d[1])
        })
        .fold(f64::INFINITY, f64::min)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1024))]

    /// Every contact is finite, has 0 < penetration ≤ r, unit normal and tangent, tangent ⟂
    /// normal; contacts are sorted deepest first; with the centre above the surface the point is
    /// r − penetration from the centre along the normal, and the first contact is the global
    /// closest point; a centre closer than r to the surface below it has a contact.
    #[test]
    fn contacts_are_well_formed(
        t in terrain(),
        cx in -3.0f64..8.0,
        r in 0.05f64..0.4,
        dz_frac in -0.5f64..2.0,
    ) {
        let cz = t.height(cx) + dz_frac * r;
        let mut out = [WheelContact::default(); MAX_CONTACTS];
        let n = t.wheel_contacts(cx, cz, r, &mut out);
        let above = cz >= t.height(cx);
        for (i, k) in out[..n].iter().enumerate() {
            let all = [k.penetration_m, k.normal_w[0], k.normal_w[1], k.tangent_w[0],
                       k.tangent_w[1], k.point_w[0], k.point_w[1]];
            prop_assert!(all.iter().all(|v| v.is_finite()), "{k:?}");
            prop_assert!(k.penetration_m > 0.0 && k.penetration_m <= r, "{k:?}");
            prop_assert!((k.normal_w[0].hypot(k.normal_w[1]) - 1.0).abs() < 1e-12, "{k:?}");
            prop_assert!((k.tangent_w[0].hypot(k.tangent_w[1]) - 1.0).abs() < 1e-12, "{k:?}");
            let perp = k.normal_w[0] * k.tangent_w[0] + k.normal_w[1] * k.tangent_w[1];
            prop_assert!(perp.abs() < 1e-12, "{k:?}");
            prop_assert!(k.soil_index < t.soils().len());
            if i > 0 {
                prop_assert!(out[i - 1].penetration_m >= k.penetration_m, "{out:?}");
            }
            if above {
                let gap = r - k.penetration_m;
                prop_assert!((k.point_w[0] + gap * k.normal_w[0] - cx).abs() < 1e-9, "{k:?}");
                prop_assert!((k.point_w[1] + gap * k.normal_w[1] - cz).abs() < 1e-9, "{k:?}");
            }
        }
        if above {
            let closest = brute_force_distance(&t, [cx, cz]);
            if closest < r {
                prop_assert!(n >= 1, "closest {closest} < r = {r} but no contact");
                prop_assert!((r - out[0].penetration_m - closest).abs() < 1e-9,
                    "first contact {:?} is not the closest point ({closest})", out[0]);
            } else {
                prop_assert_eq!(n, 0, "closest {} ≥ r = {} but contacts {:?}", closest, r, out);
            }
        } else {
            prop_assert_eq!(n, 1);
            prop_assert_eq!(out[0].penetration_m, r);
        }
    }

    /// A centre higher than the highest ground within ±r, by more than r, has no contact.
    #[test]
    fn no_contact_above_the_footprint(
        t in terrain(),
        cx in -3.0f64..8.0,
        r in 0.05f64..0.4,
        clearance in 1e-9f64..0.5,
    ) {
        let cz = t.max_height(cx - r, cx + r) + r + clearance;
        let mut out = [WheelContact::default(); MAX_CONTACTS];
        prop_assert_eq!(t.wheel_contacts(cx, cz, r, &mut out), 0);
    }
}

// ---- Rigid obstacles (docs/physics.md, “Rigid obstacles”) ----

fn config(json: &str) -> TerrainConfig {
    serde_json::from_str(json).unwrap()
}

#[test]
fn a_rigid_step_is_a_ledge_of_rock_on_level_soil() {
    // A 45° face from (1, 0) to (1.1, 0.1), then level rock; the soil stays flat under it.
    let t = config(
        r#"{"profile": {"family": "step", "start_m": 1.0, "height_m": 0.1, "rigid": true}}"#,
    )
    .build(0)
    .unwrap();
    let rock = t.bedrock().expect("a rigid step has bedrock");
    let floor = -bekker_env_core::terrain::BEDROCK_FLOOR_DEPTH_M;
    // Left of the step the bedrock is its floor; then a wall up to the soil surface, the face, the
    // top for ever.
    assert_eq!(
        rock.vertices(),
        &[[0.0, floor], [1.0, floor], [1.0, 0.0], [1.1, 0.1]]
    );
    assert_eq!(t.profile_height(2.0), 0.0);
    assert!(
        (t.height(1.05) - 0.05).abs() < TOL,
        "the surface climbs the face"
    );
    assert_eq!(t.height(5.0), 0.1);
    assert_eq!(t.height(0.5), 0.0);
    // A wheel resting on the top touches the rock only (the soil is 0.1 m below it).
    let mut out = [WheelContact::default(); MAX_CONTACTS];
    assert_eq!(t.wheel_contacts(3.0, 0.1 + R - 0.001, R, &mut out), 0);
    assert_eq!(t.rock_contacts(3.0, 0.1 + R - 0.001, R, &mut out), 1);
    assert!((out[0].penetration_m - 0.001).abs() < 1e-12);
    assert_eq!(out[0].normal_w, [0.0, 1.0]);
    // Against a vertical rigid face, a wheel centred below its top meets the wall along the
    // horizontal (penetration r − the distance to the wall), and keeps its soil contact.
    let t = config(
        r#"{"profile": {"family": "step", "start_m": 1.0, "height_m": 0.1,
            "face_angle_deg": 90.0, "rigid": true}}"#,
    )
    .build(0)
    .unwrap();
    let (cx, cz) = (1.0 - R + 0.002, 0.09);
    assert_eq!(t.rock_contacts(cx, cz, R, &mut out), 1);
    assert!((out[0].penetration_m - 0.002).abs() < 1e-12, "{:?}", out[0]);
    assert!((out[0].normal_w[0] + 1.0).abs() < 1e-12);
    assert_eq!(t.wheel_contacts(cx, cz, R, &mut out), 1);
    assert!(
        (out[0].penetration_m - (R - cz)).abs() < 1e-12,
        "the soil contact stays"
    );
}

#[test]
fn a_rigid_step_must_rise_and_rock_fields_are_range_checked() {
    for (json, field) in [
        (
            r#"{"profile": {"family": "step", "height_m": -0.1, "rigid": true}}"#,
            "terrain.profile.height_m",
        ),
        (
            r#"{"rock": {"friction_coefficient": -0.1}}"#,
            "terrain.rock.friction_coefficient",
        ),
        (
            r#"{"rock": {"stiffness_n_m": 10.0}}"#,
            "terrain.rock.stiffness_n_m",
        ),
        (
            r#"{"rock": {"friction_velocity_m_s": 0.0}}"#,
            "terrain.rock.friction_velocity_m_s",
        ),
        (
            r#"{"rock_patches": [{"x_start_m": 1.0, "x_end_m": 1.0}]}"#,
            "terrain.rock_patches[0].x_end_m",
        ),
        (
            r#"{"profile": {"family": "rough", "rigid_rock_fraction": 1.5}}"#,
            "terrain.profile.rigid_rock_fraction",
        ),
    ] {
        let err = config(json).build(0).unwrap_err().to_string();
        assert!(err.contains(field), "{json}: {err}");
    }
}

#[test]
fn making_rocks_rigid_changes_what_they_are_made_of_not_the_ground_s_shape() {
    // The same seed with every rock of soil, half of them rigid and all rigid: the surface (the
    // higher of soil and rock) is the same at every sample; a rigid rock is missing from the soil
    // profile and present in the bedrock.
    let rough = |fraction: f64| {
        config(&format!(
            r#"{{"profile": {{"family": "rough", "rocks_per_m": 2.0, "rock_height_m": 0.06,
                "rigid_rock_fraction": {fraction}, "length_m": 12.0}}}}"#
        ))
        .build(11)
        .unwrap()
    };
    let (soil, half, rock) = (rough(0.0), rough(0.5), rough(1.0));
    assert!(soil.bedrock().is_none());
    assert!(half.bedrock().is_some() && rock.bedrock().is_some());
    let mut differs = 0;
    for v in soil.vertices() {
        let x = v[0];
        for t in [&half, &rock] {
            assert!((t.height(x) - v[1]).abs() < 1e-12, "x = {x}");
        }
        if (half.profile_height(x) - v[1]).abs() > 1e-6 {
            differs += 1;
        }
    }
    assert!(differs > 0, "some rocks are rigid at 0.5");
    // All rigid: the soil is the roughness alone, lower than the surface wherever a rock stands.
    let lower = soil
        .vertices()
        .iter()
        .filter(|v| rock.profile_height(v[0]) < v[1] - 1e-6)
        .count();
    assert!(lower > differs, "{lower} samples under rocks");
    // The fraction-0 terrain is the one built before rigid rocks existed (no field written).
    let json = serde_json::to_string(&config(r#"{"profile": {"family": "rough"}}"#)).unwrap();
    assert!(
        !json.contains("rigid") && !json.contains("rock_patches"),
        "{json}"
    );
}

#[test]
fn an_outcrop_covers_the_soil_it_stands_on() {
    // Rock flush with a flat surface over [0, 2): a wheel there touches rock, never soil; beyond,
    // soil; a wheel astride the end sees the low wall of the outcrop when it is sunk.
    let t = config(r#"{"rock_patches": [{"x_start_m": 0.0, "x_end_m": 2.0}]}"#)
        .build(0)
        .unwrap();
    let mut out = [WheelContact::default(); MAX_CONTACTS];
    assert_eq!(t.wheel_contacts(1.0, R - 0.001, R, &mut out), 0);
    assert_eq!(t.rock_contacts(1.0, R - 0.001, R, &mut out), 1);
    assert_eq!(t.wheel_contacts(3.0, R - 0.001, R, &mut out), 1);
    assert_eq!(t.rock_contacts(3.0, R - 0.001, R, &mut out), 0);
    assert_eq!(t.height(1.0), 0.0);
}

#[test]
fn far_down_a_slope_past_an_outcrop_the_soil_is_soil_again() {
    // The bedrock's floor follows the soil, so a downhill slope that falls for ever never drops
    // below it: 200 m past an outcrop (28 m lower at 8°) a wheel meets soil, not rock.
    let t = config(
        r#"{"profile": {"family": "slope", "run_in_m": 0.0, "angle_deg": -8.0},
            "rock_patches": [{"x_start_m": -1.0, "x_end_m": 2.0}]}"#,
    )
    .build(0)
    .unwrap();
    let x = 200.0;
    let h = t.profile_height(x);
    assert!((t.height(x) - h).abs() < 1e-9);
    let (cx, cz) = (x, h + R - 0.005);
    let mut out = [WheelContact::default(); MAX_CONTACTS];
    assert_eq!(t.rock_contacts(cx, cz, R, &mut out), 0);
    assert_eq!(t.wheel_contacts(cx, cz, R, &mut out), 1);
    // On the outcrop, rock.
    assert_eq!(
        t.rock_contacts(0.5, t.height(0.5) + R - 0.001, R, &mut out),
        1
    );
}
