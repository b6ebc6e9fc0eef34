//! The built terrain's polyline and its uniform grid over x: height, slope and soil lookups.

use super::{RockConfig, Terrain, try_vec};
use crate::error::Result;
use crate::physics::soil::SoilParams;

/// One straight piece of the profile, walked towards +x.
#[derive(Debug, Clone, Copy)]
pub(super) struct Segment {
    /// Start point (x, z), m.
    pub(super) start: [f64; 2],
    /// Unit direction from start to end (x component ≥ 0).
    pub(super) dir: [f64; 2],
    /// Length, m.
    pub(super) len_m: f64,
    /// Arc length of `start` along the profile from the first vertex, m.
    pub(super) arc_start_m: f64,
}

impl Segment {
    pub(super) fn new(start: [f64; 2], end: [f64; 2], arc_start_m: f64) -> Self {
        let d = sub(end, start);
        let len_m = dot(d, d).sqrt();
        let dir = if len_m > 0.0 {
            [d[0] / len_m, d[1] / len_m]
        } else {
            [1.0, 0.0]
        };
        Self {
            start,
            dir,
            len_m,
            arc_start_m,
        }
    }

    /// Outward (air-side) unit normal: the direction rotated by +90°. x never decreases along
    /// the profile, so it points up, or sideways on a vertical wall — towards the air.
    pub(super) fn outward(&self) -> [f64; 2] {
        [-self.dir[1], self.dir[0]]
    }

    /// Closest point of the segment to `c`.
    pub(super) fn foot(&self, c: [f64; 2]) -> Foot {
        let along_m = dot(sub(c, self.start), self.dir);
        let clamped = along_m.clamp(0.0, self.len_m);
        let point = [
            self.start[0] + clamped * self.dir[0],
            self.start[1] + clamped * self.dir[1],
        ];
        let gap = sub(c, point);
        Foot {
            along_m,
            point,
            distance_sq: dot(gap, gap),
            arc_m: self.arc_start_m + clamped,
        }
    }
}

/// Point of one segment closest to the wheel centre.
#[derive(Clone, Copy)]
pub(super) struct Foot {
    /// Unclamped position of the perpendicular foot along the segment from its start, m.
    pub(super) along_m: f64,
    /// The closest point (clamped to the segment), m.
    pub(super) point: [f64; 2],
    /// Squared distance from the centre to `point`, m².
    pub(super) distance_sq: f64,
    /// Arc length of `point` along the profile, m.
    pub(super) arc_m: f64,
}

impl Terrain {
    /// Flat ground (h = 0) of `lunar-nominal` soil.
    pub fn flat() -> Terrain {
        match Self::from_polyline(
            vec![[0.0, 0.0], [1.0, 0.0]],
            0.0,
            0.0,
            vec![SoilParams::default()],
            Vec::new(),
        ) {
            Ok(terrain) => terrain,
            // Two vertices: only an exhausted heap fails, and `vec!` would have aborted first.
            Err(e) => unreachable!("the flat terrain has two vertices: {e}"),
        }
    }

    /// Builds the terrain from a validated polyline (at least 2 vertices after removing
    /// consecutive duplicates, x non-decreasing, not all at one x). Its allocations are checked.
    pub(super) fn from_polyline(
        mut vertices: Vec<[f64; 2]>,
        left_slope: f64,
        right_slope: f64,
        soils: Vec<SoilParams>,
        patches: Vec<(f64, f64)>,
    ) -> Result<Terrain> {
        vertices.dedup();
        let mut segments = try_vec(vertices.len().saturating_sub(1), "segments")?;
        let mut arc_m = 0.0;
        for pair in vertices.windows(2) {
            let segment = Segment::new(pair[0], pair[1], arc_m);
            arc_m += segment.len_m;
            segments.push(segment);
        }
        let unit = |slope: f64| {
            let norm = (1.0 + slope * slope).sqrt();
            [1.0 / norm, slope / norm]
        };
        let span_m = vertices[vertices.len() - 1][0] - vertices[0][0];
        let cells = segments.len().clamp(1, 1 << 22);
        let cell_m = if span_m > 0.0 {
            span_m / cells as f64
        } else {
            1.0
        };
        let mut terrain = Terrain {
            vertices,
            segments,
            left_slope,
            right_slope,
            left_dir: unit(left_slope),
            right_dir: unit(right_slope),
            cell_m,
            cell_first_segment: {
                let mut grid = try_vec(cells, "grid cells")?;
                grid.resize(cells, 0);
                grid
            },
            soils,
            patches,
            bedrock: None,
            rock: RockConfig::default(),
        };
        // cell_first_segment[c] = the first segment whose end vertex maps to a cell ≥ c. Because
        // `cell_of` is monotone, a segment before it ends in an earlier cell, hence left of any
        // x in cell c, so it never lies under such an x.
        let mut filled = 0;
        for k in 0..terrain.segment_count() {
            let end_cell = terrain.cell_of(terrain.vertices[k + 1][0]);
            while filled <= end_cell && filled < cells {
                terrain.cell_first_segment[filled] = k;
                filled += 1;
            }
        }
        Ok(terrain)
    }

    /// Number of polyline segments (vertices − 1).
    pub(super) fn segment_count(&self) -> usize {
        self.vertices.len() - 1
    }

    /// Grid cell of `x`, clamped to the grid (NaN maps to cell 0). Monotone in `x`.
    pub(super) fn cell_of(&self, x: f64) -> usize {
        // `as usize` saturates: negative and NaN give 0.
        (((x - self.vertices[0][0]) / self.cell_m) as usize).min(self.cell_first_segment.len() - 1)
    }

    /// The first segment k whose end vertex is right of `x` (x_{k+1} > x), or the segment count
    /// if there is none.
    pub(super) fn first_segment_ending_after(&self, x: f64) -> usize {
        let mut k = self.cell_first_segment[self.cell_of(x)];
        while k < self.segment_count() && self.vertices[k + 1][0] <= x {
            k += 1;
        }
        k
    }

    /// Height of the ground surface at x, m: the soil profile's h(x), or the top of a rigid
    /// obstacle where one stands higher ([`Terrain::bedrock`]). Right-continuous: on a vertical
    /// wall it is the height at the wall's foot or top that continues to the right. NaN for NaN.
    pub fn height(&self, x_m: f64) -> f64 {
        let soil = self.profile_height(x_m);
        match &self.bedrock {
            Some(rock) => soil.max(rock.profile_height(x_m)),
            None => soil,
        }
    }

    /// Height h(x) of the soil profile alone, m (see [`Terrain::height`]).
    pub fn profile_height(&self, x_m: f64) -> f64 {
        let first = self.vertices[0];
        let last = self.vertices[self.vertices.len() - 1];
        if x_m.is_nan() {
            f64::NAN
        } else if x_m < first[0] {
            extend(first[0], first[1], self.left_slope, x_m)
        } else if x_m >= last[0] {
            extend(last[0], last[1], self.right_slope, x_m)
        } else {
            // x_k ≤ x < x_{k+1}, so the segment is not vertical.
            let k = self.first_segment_ending_after(x_m);
            let (a, b) = (self.vertices[k], self.vertices[k + 1]);
            a[1] + (b[1] - a[1]) * (x_m - a[0]) / (b[0] - a[0])
        }
    }

    /// Slope angle atan(dh/dx) of the profile at x, rad (positive uphill in +x). At a vertex it is
    /// the angle of the segment to the right. NaN for NaN.
    pub fn slope_angle(&self, x_m: f64) -> f64 {
        let first = self.vertices[0];
        let last = self.vertices[self.vertices.len() - 1];
        if x_m.is_nan() {
            f64::NAN
        } else if x_m < first[0] {
            self.left_slope.atan()
        } else if x_m >= last[0] {
            self.right_slope.atan()
        } else {
            let k = self.first_segment_ending_after(x_m);
            let (a, b) = (self.vertices[k], self.vertices[k + 1]);
            (b[1] - a[1]).atan2(b[0] - a[0])
        }
    }

    /// Highest point of the soil profile over the closed interval [x_lo, x_hi], m (the bounds may
    /// come in either order). Exact for the polyline: the maximum is at a bound or at a vertex.
    pub fn max_height(&self, x_lo_m: f64, x_hi_m: f64) -> f64 {
        let (lo, hi) = if x_lo_m <= x_hi_m {
            (x_lo_m, x_hi_m)
        } else {
            (x_hi_m, x_lo_m)
        };
        let mut max = self.profile_height(lo).max(self.profile_height(hi));
        let start = self.vertices.partition_point(|v| v[0] < lo);
        for v in self.vertices[start..].iter().take_while(|v| v[0] <= hi) {
            max = max.max(v[1]);
        }
        max
    }

    /// The polyline's vertices (x, z), m, x non-decreasing; the profile continues straight beyond
    /// the first and the last one. For plotting and inspection.
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices
    }

    /// The resolved soils: index 0 is the base soil, then one per patch in config order.
    pub fn soils(&self) -> &[SoilParams] {
        &self.soils
    }

    /// Index into [`Terrain::soils`] of the soil under `x_m`: the last patch whose
    /// [x_start, x_end) holds x, else 0 (the base soil). Linear in the number of patches.
    pub fn soil_index(&self, x_m: f64) -> usize {
        self.patches
            .iter()
            .rposition(|&(start, end)| start <= x_m && x_m < end)
            .map_or(0, |i| i + 1)
    }
}

pub(super) fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

pub(super) fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// z component of the cross product a × b.
pub(super) fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Height of a straight extension from `(x0, h0)` with slope `s` at `x` (exact h0 when s = 0, so
/// an infinite x gives a finite height on flat ground).
pub(super) fn extend(x0: f64, h0: f64, s: f64, x: f64) -> f64 {
    if s == 0.0 { h0 } else { h0 + (x - x0) * s }
}
