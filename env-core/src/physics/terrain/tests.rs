//! Unit tests of the module (they reach its private items).

use super::contact::{Candidate, KEPT_CANDIDATES};
use super::grid::dot;
use super::*;

/// The grid lookup agrees with a brute-force search on an irregular profile, including
/// points on vertices, between them and outside the grid.
#[test]
fn grid_lookup_matches_brute_force() {
    let points = vec![
        [-1.0, 0.0],
        [-0.99, 0.1],
        [0.0, 0.2],
        [0.001, -0.3],
        [3.0, 0.0],
        [3.5, 1.0],
    ];
    let t = Terrain::from_polyline(
        points.clone(),
        0.0,
        0.0,
        vec![SoilParams::default()],
        vec![],
    )
    .unwrap();
    let mut x = -2.0;
    while x < 4.0 {
        let want = (0..points.len() - 1)
            .find(|&k| points[k + 1][0] > x)
            .unwrap_or(points.len() - 1);
        assert_eq!(t.first_segment_ending_after(x), want, "x = {x}");
        x += 0.0007;
    }
    for p in &points {
        let want = (0..points.len() - 1)
            .find(|&k| points[k + 1][0] > p[0])
            .unwrap_or(points.len() - 1);
        assert_eq!(t.first_segment_ending_after(p[0]), want);
    }
}

/// Picks the contacts from every candidate by the documented rules, allocating freely.
fn reference_contacts(t: &Terrain, c: [f64; 2], r: f64) -> (Vec<Candidate>, Vec<Candidate>) {
    let bounds = (c[0] - r, c[0] + r);
    let mut all = Vec::new();
    t.for_each_local_minimum(t.window(bounds.0, bounds.1), bounds, c, r, |k| all.push(k));
    let mut picked: Vec<Candidate> = Vec::new();
    for k in &all {
        if picked.first().is_none_or(|f| k.distance < f.distance) {
            picked = vec![*k];
        }
    }
    let first = picked[0];
    let max_cos = SECOND_CONTACT_MIN_ANGLE_DEG.to_radians().cos();
    let second = all
        .iter()
        .filter(|k| {
            (k.arc_m - first.arc_m).abs() > SECOND_CONTACT_MIN_SEPARATION * r
                && dot(k.normal, first.normal) < max_cos
        })
        .fold(None::<Candidate>, |best, k| {
            if best.is_none_or(|b| k.distance < b.distance) {
                Some(*k)
            } else {
                best
            }
        });
    picked.extend(second);
    (all, picked)
}

/// A finely sampled arc barely wider than the wheel puts a minimum on every segment, more than
/// `wheel_contacts` keeps; its fallback scan must pick what the rules pick.
#[test]
fn many_candidates_fall_back_to_a_second_scan() {
    let arc_radius_m = 0.151;
    let points: Vec<[f64; 2]> = (-60..=60)
        .map(|deg| {
            let a = f64::from(deg).to_radians();
            [arc_radius_m * a.sin(), arc_radius_m * (1.0 - a.cos())]
        })
        .collect();
    let t = Terrain::from_polyline(points, 0.0, 0.0, vec![SoilParams::default()], vec![]).unwrap();
    let (r, c) = (0.15, [0.001, arc_radius_m - 0.005]);
    let (all, picked) = reference_contacts(&t, c, r);
    assert!(all.len() > KEPT_CANDIDATES, "{} candidates", all.len());
    let mut out = [WheelContact::default(); MAX_CONTACTS];
    let n = t.wheel_contacts(c[0], c[1], r, &mut out);
    assert_eq!(n, picked.len());
    for (got, want) in out.iter().zip(&picked) {
        assert_eq!(got.point_w, want.point);
        assert_eq!(got.normal_w, want.normal);
        assert_eq!(got.penetration_m, r - want.distance);
    }
}

#[test]
fn v_ditch_has_one_bottom_vertex() {
    // top width exactly 2 depth / tan(45°): bottom width 0.
    let cfg = TerrainConfig {
        profile: TerrainFamily::Ditch {
            start_m: 0.0,
            depth_m: 0.1,
            top_width_m: 0.2,
            wall_angle_deg: 45.0,
        },
        ..TerrainConfig::default()
    };
    let t = cfg.build(0).unwrap();
    assert_eq!(t.vertices().len(), 3);
    assert!((t.height(0.1) + 0.1).abs() < 1e-12);
}
