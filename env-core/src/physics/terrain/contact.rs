//! Wheel–terrain contact: the regions where a wheel circle meets the polyline, deepest first
//! (see the module docs of [`crate::physics::terrain`]).

use super::grid::{Foot, Segment, cross, dot, sub};
use super::{
    MAX_CONTACTS, SECOND_CONTACT_MIN_ANGLE_DEG, SECOND_CONTACT_MIN_SEPARATION, Terrain,
    WheelContact,
};

/// A local minimum of the centre-to-profile distance.
#[derive(Clone, Copy, Default)]
pub(super) struct Candidate {
    pub(super) point: [f64; 2],
    pub(super) distance: f64,
    pub(super) normal: [f64; 2],
    pub(super) arc_m: f64,
}

/// A rock's top within this of the soil's surface covers it, m (see [`Terrain::wheel_contacts`]).
pub(super) const COVER_TOLERANCE_M: f64 = 1e-9;

/// How many contact candidates [`Terrain::wheel_contacts`] keeps from its first scan before it
/// falls back to scanning again for the second contact.
pub(super) const KEPT_CANDIDATES: usize = 16;

/// Tolerance on the convexity test of a vertex (cross product of unit normals): below it the
/// vertex is treated as straight.
pub(super) const STRAIGHT_TOLERANCE: f64 = 1e-12;

impl Terrain {
    /// Segment `j` of the extended polyline: j = 0 is the left extension, 1..=segments the
    /// polyline's segments, segments + 1 the right extension. The extensions are cut to reach
    /// 1 m past [lo, hi], which covers every point within r of a centre whose footprint is
    /// [lo, hi].
    pub(super) fn virtual_segment(&self, j: usize, lo: f64, hi: f64) -> Segment {
        let count = self.segment_count();
        if j == 0 {
            let v = self.vertices[0];
            let len_m = ((v[0] - lo).max(0.0) + 1.0) / self.left_dir[0];
            Segment {
                start: [
                    v[0] - len_m * self.left_dir[0],
                    v[1] - len_m * self.left_dir[1],
                ],
                dir: self.left_dir,
                len_m,
                arc_start_m: -len_m,
            }
        } else if j <= count {
            self.segments[j - 1]
        } else {
            let last = self.segments[count - 1];
            Segment {
                start: self.vertices[count],
                dir: self.right_dir,
                len_m: ((hi - self.vertices[count][0]).max(0.0) + 1.0) / self.right_dir[0],
                arc_start_m: last.arc_start_m + last.len_m,
            }
        }
    }

    /// Range [j_lo, j_hi] of extended-polyline segments (see [`Terrain::virtual_segment`]) whose
    /// x-range overlaps [lo, hi].
    pub(super) fn window(&self, lo: f64, hi: f64) -> (usize, usize) {
        let count = self.segment_count();
        let j_lo = if lo <= self.vertices[0][0] {
            0
        } else {
            self.first_segment_ending_after(lo) + 1
        };
        let mut j_hi = j_lo;
        // The start x of segment j (j ≥ 1) is vertices[j − 1].x.
        while j_hi <= count && self.vertices[j_hi][0] <= hi {
            j_hi += 1;
        }
        (j_lo, j_hi)
    }

    /// Calls `visit` with every local minimum of the centre-to-profile distance closer than
    /// `radius_m`, over segments [j_lo, j_hi], that lies on the air side (see the module docs).
    /// Allocates nothing.
    pub(super) fn for_each_local_minimum(
        &self,
        (j_lo, j_hi): (usize, usize),
        (lo, hi): (f64, f64),
        c: [f64; 2],
        radius_m: f64,
        mut visit: impl FnMut(Candidate),
    ) {
        let radius_sq = radius_m * radius_m;
        let tiny = f64::EPSILON * radius_m;
        let mut prev: Option<(Segment, Foot)> = None;
        for j in j_lo..=j_hi {
            let seg = self.virtual_segment(j, lo, hi);
            let cur = seg.foot(c);
            // A vertex minimum: the previous segment is closest at its end, this one at its start.
            if let Some((prev_seg, p)) = prev
                && p.along_m >= prev_seg.len_m
                && cur.along_m <= 0.0
            {
                let gap = sub(c, seg.start);
                let distance_sq = dot(gap, gap);
                if distance_sq < radius_sq {
                    let distance = distance_sq.sqrt();
                    let (prev_out, cur_out) = (prev_seg.outward(), seg.outward());
                    if distance > tiny {
                        let normal = [gap[0] / distance, gap[1] / distance];
                        // At a convex vertex (the profile turns clockwise) the centres closest to
                        // the vertex from both sides lie in the air, in the wedge between the two
                        // outward normals; at a concave one they lie in the ground, so those are
                        // not contacts. A straight (collinear) vertex counts if c is above it.
                        let turn = cross(prev_out, cur_out);
                        if turn < -STRAIGHT_TOLERANCE
                            || (turn <= STRAIGHT_TOLERANCE && dot(normal, cur_out) >= 0.0)
                        {
                            visit(Candidate {
                                point: seg.start,
                                distance,
                                normal,
                                arc_m: seg.arc_start_m,
                            });
                        }
                    } else {
                        // The centre is on the vertex: the mean of the two outward normals.
                        let sum = [prev_out[0] + cur_out[0], prev_out[1] + cur_out[1]];
                        let len = dot(sum, sum).sqrt();
                        let normal = if len > 0.0 {
                            [sum[0] / len, sum[1] / len]
                        } else {
                            cur_out
                        };
                        visit(Candidate {
                            point: seg.start,
                            distance,
                            normal,
                            arc_m: seg.arc_start_m,
                        });
                    }
                }
            }
            // A perpendicular foot inside the segment, with c on its air side.
            if cur.along_m > 0.0 && cur.along_m < seg.len_m && cur.distance_sq < radius_sq {
                let outward = seg.outward();
                if dot(sub(c, cur.point), outward) >= 0.0 {
                    visit(Candidate {
                        point: cur.point,
                        distance: cur.distance_sq.sqrt(),
                        normal: outward,
                        arc_m: cur.arc_m,
                    });
                }
            }
            prev = Some((seg, cur));
        }
    }

    pub(super) fn contact(&self, candidate: Candidate, penetration_m: f64) -> WheelContact {
        let n = candidate.normal;
        WheelContact {
            penetration_m,
            normal_w: n,
            tangent_w: [n[1], -n[0]],
            point_w: candidate.point,
            soil_index: self.soil_index(candidate.point[0]),
        }
    }

    /// Contacts of a wheel circle (centre (cx, cz), radius r, all m) with the soil profile, except
    /// where a rigid obstacle covers the soil ([`Terrain::rock_contacts`] gives those).
    ///
    /// Writes up to [`MAX_CONTACTS`] separate contact regions into `out`, deepest first, and
    /// returns how many; entries past that count are reset to [`WheelContact::default`]. The
    /// algorithm (local minima of the centre-to-profile distance, merged into regions) and the
    /// deep case (centre below the surface: one contact with penetration r) are described in the
    /// module docs. Returns 0 for a non-finite centre or a radius that is not finite and positive.
    /// Allocates nothing.
    pub fn wheel_contacts(
        &self,
        center_x_m: f64,
        center_z_m: f64,
        radius_m: f64,
        out: &mut [WheelContact; MAX_CONTACTS],
    ) -> usize {
        let mut count = self.find_contacts(center_x_m, center_z_m, radius_m, out);
        if let Some(rock) = self.bedrock.as_deref() {
            // Soil under a rigid obstacle (the rock's top at or above the soil's surface there,
            // to a nanometre: an outcrop copies the soil's shape) is covered by it: no wheel
            // reaches it.
            let mut kept = 0;
            for k in 0..count {
                let p = out[k].point_w;
                if rock.profile_height(p[0]) < p[1] - COVER_TOLERANCE_M {
                    out[kept] = out[k];
                    kept += 1;
                }
            }
            count = kept;
        }
        for slot in &mut out[count..] {
            *slot = WheelContact::default();
        }
        count
    }

    pub(super) fn find_contacts(
        &self,
        cx: f64,
        cz: f64,
        r: f64,
        out: &mut [WheelContact; MAX_CONTACTS],
    ) -> usize {
        if !(cx.is_finite() && cz.is_finite() && r.is_finite() && r > 0.0) {
            return 0;
        }
        let c = [cx, cz];
        let bounds = (cx - r, cx + r);
        let window = self.window(bounds.0, bounds.1);

        if cz < self.profile_height(cx) {
            // Inside the ground: the closest surface point over the footprint (the segment under
            // cx is always in it), with its segment's outward normal.
            let mut best: Option<(Segment, Foot)> = None;
            for j in window.0..=window.1 {
                let seg = self.virtual_segment(j, bounds.0, bounds.1);
                let foot = seg.foot(c);
                if best.is_none_or(|(_, f)| foot.distance_sq < f.distance_sq) {
                    best = Some((seg, foot));
                }
            }
            return match best {
                Some((seg, foot)) => {
                    let candidate = Candidate {
                        point: foot.point,
                        distance: foot.distance_sq.sqrt(),
                        normal: seg.outward(),
                        arc_m: foot.arc_m,
                    };
                    out[0] = self.contact(candidate, r);
                    1
                }
                None => 0,
            };
        }

        // One scan finds the deepest minimum and keeps the first few; the second contact is then
        // picked from those, or by a second scan if they did not all fit (a long concave
        // stretch of a finely sampled profile can have a minimum on every segment).
        let mut first: Option<Candidate> = None;
        let mut kept = [Candidate::default(); KEPT_CANDIDATES];
        let mut kept_count = 0;
        let mut overflow = false;
        self.for_each_local_minimum(window, bounds, c, r, |cand| {
            if first.is_none_or(|f| cand.distance < f.distance) {
                first = Some(cand);
            }
            if kept_count < KEPT_CANDIDATES {
                kept[kept_count] = cand;
                kept_count += 1;
            } else {
                overflow = true;
            }
        });
        let Some(first) = first else {
            return 0;
        };
        out[0] = self.contact(first, r - first.distance);

        let min_separation_m = SECOND_CONTACT_MIN_SEPARATION * r;
        let max_cos = SECOND_CONTACT_MIN_ANGLE_DEG.to_radians().cos();
        let mut second: Option<Candidate> = None;
        let mut consider = |cand: Candidate| {
            if (cand.arc_m - first.arc_m).abs() > min_separation_m
                && dot(cand.normal, first.normal) < max_cos
                && second.is_none_or(|s| cand.distance < s.distance)
            {
                second = Some(cand);
            }
        };
        if overflow {
            self.for_each_local_minimum(window, bounds, c, r, &mut consider);
        } else {
            kept[..kept_count].iter().copied().for_each(&mut consider);
        }
        match second {
            Some(s) => {
                out[1] = self.contact(s, r - s.distance);
                2
            }
            None => 1,
        }
    }
}
