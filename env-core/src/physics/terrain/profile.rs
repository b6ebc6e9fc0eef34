//! Sampling a profile family into the terrain's polyline: exact vertices for flat, slope, ditch,
//! step and profile; seeded roughness and rocks on a uniform grid for rough.

use std::f64::consts::{PI, TAU};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::config::{TerrainFamily, ditch_wall_run_m, rough_grid};
use super::rock::RockPiece;
use super::{ROUGH_COMPONENTS, try_vec};
use crate::error::Result;

/// A family's shape: the soil polyline, the slopes dh/dx of its left and right extensions, and
/// its rigid obstacles.
pub(super) type Shape = (Vec<[f64; 2]>, f64, f64, Vec<RockPiece>);

impl TerrainFamily {
    /// The soil polyline, the slopes dh/dx of its left and right extensions, and the family's
    /// rigid obstacles. Assumes `validate` passed. Allocations sized by the config are checked (a
    /// config error, not an abort).
    pub(super) fn polyline(&self, resolution_m: f64, seed: u64) -> Result<Shape> {
        let mut pieces = Vec::new();
        let (vertices, left, right) = match *self {
            Self::Flat {} => (vec![[0.0, 0.0], [1.0, 0.0]], 0.0, 0.0),
            Self::Slope {
                run_in_m,
                angle_deg,
            } => (
                vec![[run_in_m - 1.0, 0.0], [run_in_m, 0.0]],
                0.0,
                angle_deg.to_radians().tan(),
            ),
            Self::Ditch {
                start_m,
                depth_m,
                top_width_m,
                wall_angle_deg,
            } => {
                let run = ditch_wall_run_m(depth_m, wall_angle_deg);
                let end_m = start_m + top_width_m;
                let middle_m = start_m + 0.5 * top_width_m;
                let mut v = vec![
                    [start_m, 0.0],
                    [(start_m + run).min(middle_m), -depth_m],
                    [(end_m - run).max(middle_m), -depth_m],
                    [end_m, 0.0],
                ];
                v.dedup(); // a V-ditch has one bottom vertex
                (v, 0.0, 0.0)
            }
            Self::Step {
                start_m,
                height_m,
                face_angle_deg,
                rigid,
            } => {
                let run = ditch_wall_run_m(height_m.abs(), face_angle_deg);
                if height_m == 0.0 {
                    (vec![[start_m, 0.0], [start_m + 1.0, 0.0]], 0.0, 0.0)
                } else if rigid {
                    // A ledge of rock on level soil: its face from the soil surface at start_m,
                    // its top level for ever.
                    pieces.push(RockPiece {
                        vertices: vec![[start_m, 0.0], [start_m + run, height_m]],
                        open_right: true,
                    });
                    (vec![[start_m, 0.0], [start_m + 1.0, 0.0]], 0.0, 0.0)
                } else {
                    (vec![[start_m, 0.0], [start_m + run, height_m]], 0.0, 0.0)
                }
            }
            Self::Rough {
                amplitude_m,
                wavelength_m,
                rocks_per_m,
                rock_height_m,
                rigid_rock_fraction,
                flat_start_m,
                length_m,
            } => {
                let rough = RoughSpec {
                    amplitude_m,
                    wavelength_m,
                    rocks_per_m,
                    rock_height_m,
                    rigid_rock_fraction,
                    flat_start_m,
                    length_m,
                };
                (rough.sample(resolution_m, seed, &mut pieces)?, 0.0, 0.0)
            }
            Self::Profile { ref points } => {
                let mut v = try_vec(points.len(), "profile points")?;
                v.extend_from_slice(points);
                (v, 0.0, 0.0)
            }
        };
        Ok((vertices, left, right, pieces))
    }
}

/// The `rough` family's parameters, gathered for the sampler.
pub(super) struct RoughSpec {
    pub(super) amplitude_m: f64,
    pub(super) wavelength_m: f64,
    pub(super) rocks_per_m: f64,
    pub(super) rock_height_m: f64,
    pub(super) rigid_rock_fraction: f64,
    pub(super) flat_start_m: f64,
    pub(super) length_m: f64,
}

impl RoughSpec {
    /// Samples the profile at x = i × resolution over [flat_start, length] (see
    /// [`TerrainFamily::Rough`] for the model), and pushes the rigid rocks onto `pieces`, one
    /// piece per run of samples under rigid rocks (their tops on the same samples: the roughness
    /// plus the rock).
    pub(super) fn sample(
        &self,
        resolution_m: f64,
        seed: u64,
        pieces: &mut Vec<RockPiece>,
    ) -> Result<Vec<[f64; 2]>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Which rocks are rigid: a stream of its own, so that the shape does not depend on it.
        let mut rigid_rng = ChaCha8Rng::seed_from_u64(seed);
        rigid_rng.set_stream(1);

        // (wavenumber 2π/λ_i, amplitude A_i, phase φ_i) of each sinusoid.
        let mut components = [(0.0_f64, 0.0_f64, 0.0_f64); ROUGH_COMPONENTS];
        let shortest_m = self.wavelength_m / 4.0;
        let mut sum_sq = 0.0;
        for (i, c) in components.iter_mut().enumerate() {
            let stratum: f64 = rng.random();
            let lambda = shortest_m * 16.0_f64.powf((i as f64 + stratum) / ROUGH_COMPONENTS as f64);
            let weight = lambda * rng.random_range(0.5..1.0);
            let phase = rng.random_range(0.0..TAU);
            sum_sq += weight * weight;
            *c = (TAU / lambda, weight, phase);
        }
        let scale = if sum_sq > 0.0 {
            self.amplitude_m * (2.0 / sum_sq).sqrt()
        } else {
            0.0
        };

        // Grid points i × resolution strictly inside (flat_start, length), plus exact vertices at
        // both ends, so that the profile is exactly flat outside [flat_start, length].
        let (first, last, count) = rough_grid(self.flat_start_m, self.length_m, resolution_m);
        let mut xs = try_vec(count, "rough samples")?;
        xs.push(self.flat_start_m);
        xs.extend(
            (first..=last)
                .map(|i| i as f64 * resolution_m)
                .filter(|&x| x > self.flat_start_m && x < self.length_m),
        );
        xs.push(self.length_m);

        let ramp = |from_edge_m: f64| {
            if from_edge_m <= 0.0 {
                0.0
            } else if from_edge_m >= self.wavelength_m {
                1.0
            } else {
                0.5 * (1.0 - (PI * from_edge_m / self.wavelength_m).cos())
            }
        };
        let mut heights: Vec<f64> = try_vec(xs.len(), "rough heights")?;
        heights.extend(xs.iter().map(|&x| {
            let weight = ramp(x - self.flat_start_m) * ramp(self.length_m - x);
            if weight > 0.0 {
                let sum: f64 = components
                    .iter()
                    .map(|&(k, a, phase)| a * (k * x + phase).sin())
                    .sum();
                weight * scale * sum
            } else {
                0.0
            }
        }));

        let mut rigid_rocks: Vec<f64> = Vec::new();
        // The roughness alone, under the rigid rocks (only kept when there are any).
        let mut rough_heights: Vec<f64> = Vec::new();
        if self.rigid_rock_fraction > 0.0 {
            rough_heights = try_vec(heights.len(), "rough heights")?;
            rough_heights.extend_from_slice(&heights);
        }
        if self.rocks_per_m > 0.0 && self.rock_height_m > 0.0 {
            let mut rocks: Vec<f64> = try_vec(xs.len(), "rock heights")?;
            rocks.resize(xs.len(), 0.0);
            if self.rigid_rock_fraction > 0.0 {
                rigid_rocks = try_vec(xs.len(), "rigid rock heights")?;
                rigid_rocks.resize(xs.len(), f64::NAN);
            }
            let mut centre_m = self.flat_start_m;
            loop {
                // Exponential gaps make a Poisson process; 1 − U is in (0, 1], so ln is finite.
                let u: f64 = rng.random();
                centre_m += -(1.0 - u).ln() / self.rocks_per_m;
                if centre_m >= self.length_m {
                    break;
                }
                let height_m = self.rock_height_m * rng.random_range(0.25..=1.0);
                let half_width_m = 2.0 * height_m;
                if centre_m - half_width_m < self.flat_start_m
                    || centre_m + half_width_m > self.length_m
                {
                    continue;
                }
                let rigid = self.rigid_rock_fraction > 0.0
                    && rigid_rng.random::<f64>() < self.rigid_rock_fraction;
                let lo = xs.partition_point(|&x| x < centre_m - half_width_m);
                let hi = xs.partition_point(|&x| x <= centre_m + half_width_m);
                let slots = if rigid {
                    &mut rigid_rocks[lo..hi]
                } else {
                    &mut rocks[lo..hi]
                };
                for (x, slot) in xs[lo..hi].iter().zip(slots) {
                    let s = x - centre_m;
                    let bump = 0.5 * height_m * (1.0 + (PI * s / half_width_m).cos());
                    // NaN (no rigid rock yet) loses to any bump.
                    *slot = slot.max(bump);
                }
            }
            // A rigid rock's top is the roughness plus the higher of itself and any soil rock
            // under it, so the ground's shape is the one with every rock of soil.
            for (rigid, &soil) in rigid_rocks.iter_mut().zip(&rocks) {
                if !rigid.is_nan() {
                    *rigid = rigid.max(soil);
                }
            }
            for (h, rock) in heights.iter_mut().zip(rocks) {
                *h += rock;
            }
        }
        // Each run of samples under rigid rocks is one piece of rock on top of the soil there.
        let mut k = 0;
        while k < rigid_rocks.len() {
            if rigid_rocks[k].is_nan() {
                k += 1;
                continue;
            }
            let start = k;
            while k < rigid_rocks.len() && !rigid_rocks[k].is_nan() {
                k += 1;
            }
            // With the samples on either side, where the rock is flush with the soil surface, so
            // that the rock's sides stand where its bump has fallen to nothing.
            let (first, end) = (start.saturating_sub(1), (k + 1).min(rigid_rocks.len()));
            let mut vertices = try_vec(end - first, "rigid rock vertices")?;
            vertices.extend((first..end).map(|i| {
                let top = if rigid_rocks[i].is_nan() {
                    heights[i]
                } else {
                    rough_heights[i] + rigid_rocks[i]
                };
                [xs[i], top]
            }));
            if vertices.len() >= 2 {
                pieces.push(RockPiece {
                    vertices,
                    open_right: false,
                });
            }
        }
        let mut vertices = try_vec(xs.len(), "rough vertices")?;
        vertices.extend(xs.into_iter().zip(heights).map(|(x, h)| [x, h]));
        Ok(vertices)
    }
}
