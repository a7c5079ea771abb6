//! The range sensors' beam model (Probabilistic Robotics, 6.3) and the
//! visitor down-weighting (beam skipping).
//!
//! For each beam and particle the expected range r* is ray-cast on the
//! distance field from the beam's mount point on the rim (a wide ultrasonic
//! cone is the minimum over `cone_rays` rays across it). A reading r with an
//! echo has the likelihood `z_hit N(r; r*, σ) + z_short λe^{-λr}/(1-e^{-λr*})
//! [r < r*] + z_rand / max`; a reading without an echo is likely (1) where
//! the map predicts none within range and has `miss_likelihood` where it
//! predicts one. Both are normalised by the mixture's peak, so a perfect
//! reading scores 1: the same number is the particle's weight factor (as a
//! tempered log) and the report's match score.
//!
//! Beam skipping: a reading that most of the particles find much nearer than
//! their map predicts is a visitor (or anything else not in the map), and
//! would only drag the particles towards the wrong walls; it is left out
//! while tracking, never more than `max_skip_fraction` of a scan.

use crate::field::DistanceField;
use crate::params::{Params, RayCast};
use crate::pose::Pose;

/// One range reading of the ring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beam {
    /// Sensor bearing in the robot frame, radians (0 ahead, CCW).
    pub bearing_rad: f64,
    /// Distance of the sensor from the robot's centre along the bearing,
    /// metres (the rim: the robot's radius).
    pub mount_m: f64,
    /// Measured range from the sensor, metres; `max_range_m` with no echo.
    pub range_m: f64,
    /// The sensor's maximum range, metres.
    pub max_range_m: f64,
    /// True when an echo came back (false: nothing within `max_range_m`).
    pub hit: bool,
}

impl Beam {
    /// True when every number is finite, the mount non-negative, the max
    /// range positive and (with an echo) the range non-negative. Invalid
    /// beams are ignored by the update.
    pub fn is_valid(&self) -> bool {
        self.bearing_rad.is_finite()
            && self.mount_m.is_finite()
            && self.mount_m >= 0.0
            && self.max_range_m.is_finite()
            && self.max_range_m > 0.0
            && (!self.hit || (self.range_m.is_finite() && self.range_m >= 0.0))
    }
}

/// A beam ready for the model: geometry in the robot frame, the reading
/// clamped to the max range.
#[derive(Debug, Clone)]
pub(crate) struct PreparedBeam {
    /// Mount point in the robot frame.
    pub mount: [f64; 2],
    /// Unit ray directions in the robot frame (one, or across the cone).
    pub rays: Vec<[f64; 2]>,
    pub max_m: f64,
    pub range_m: f64,
    pub hit: bool,
    /// `exp(-lambda_short * range_m)`, for the short-reading term.
    pub short_exp: f64,
}

/// The valid beams of a scan, prepared; invalid ones are dropped.
pub(crate) fn prepare(beams: &[Beam], params: &Params) -> Vec<PreparedBeam> {
    beams
        .iter()
        .filter(|b| b.is_valid())
        .map(|b| {
            let hit = b.hit && b.range_m < b.max_range_m;
            let n = if b.max_range_m >= params.cone_min_max_range_m {
                params.cone_rays
            } else {
                1
            };
            let rays = (0..n)
                .map(|k| {
                    let off = if n == 1 {
                        0.0
                    } else {
                        -0.5 * params.cone_width_rad
                            + params.cone_width_rad * k as f64 / (n - 1) as f64
                    };
                    let a = b.bearing_rad + off;
                    [a.cos(), a.sin()]
                })
                .collect();
            PreparedBeam {
                mount: [
                    b.mount_m * b.bearing_rad.cos(),
                    b.mount_m * b.bearing_rad.sin(),
                ],
                rays,
                max_m: b.max_range_m,
                range_m: if hit { b.range_m } else { b.max_range_m },
                hit,
                short_exp: (-params.lambda_short * if hit { b.range_m } else { b.max_range_m })
                    .exp(),
            }
        })
        .collect()
}

/// Expected range of `beam` for a robot at (x, y) with heading (sin, cos).
#[inline]
pub(crate) fn expected_range(
    field: &DistanceField,
    cast: RayCast,
    x: f64,
    y: f64,
    s: f64,
    c: f64,
    beam: &PreparedBeam,
) -> f64 {
    let ox = x + c * beam.mount[0] - s * beam.mount[1];
    let oy = y + s * beam.mount[0] + c * beam.mount[1];
    let mut best = beam.max_m;
    for r in &beam.rays {
        let dx = c * r[0] - s * r[1];
        let dy = s * r[0] + c * r[1];
        let t = match cast {
            RayCast::SphereTrace => field.sphere_trace(ox, oy, dx, dy, best),
            RayCast::GridMarch => field.march(ox, oy, dx, dy, best),
        };
        if t < best {
            best = t;
        }
    }
    best
}

/// Expected ranges of all `beams` for a robot at (x, y) with heading
/// (sin, cos), appended to `out`; `rays` and `ranges` are scratch. Sphere
/// tracing casts every ray of the scan in one interleaved batch; a beam whose
/// mount point is farther than its max range from everything needs no ray,
/// and the rays of a cone share their first step.
#[allow(clippy::too_many_arguments)]
pub(crate) fn expected_ranges(
    field: &DistanceField,
    cast: RayCast,
    (x, y, s, c): (f64, f64, f64, f64),
    beams: &[PreparedBeam],
    rays: &mut Vec<[f64; 6]>,
    ranges: &mut Vec<f64>,
    out: &mut Vec<f32>,
) {
    if cast == RayCast::GridMarch {
        out.extend(
            beams
                .iter()
                .map(|b| expected_range(field, cast, x, y, s, c, b) as f32),
        );
        return;
    }
    // Per beam: a known range (no ray needed), or NaN until its rays are
    // traced.
    let first = out.len();
    rays.clear();
    for b in beams {
        let ox = x + c * b.mount[0] - s * b.mount[1];
        let oy = y + s * b.mount[0] + c * b.mount[1];
        match field.free_step(ox, oy) {
            None => out.push(0.0),
            // Nothing within the max range in any direction.
            Some(step) if step >= b.max_m => out.push(b.max_m as f32),
            Some(step) => {
                out.push(f32::NAN);
                for r in &b.rays {
                    rays.push([
                        ox,
                        oy,
                        c * r[0] - s * r[1],
                        s * r[0] + c * r[1],
                        b.max_m,
                        step,
                    ]);
                }
            }
        }
    }
    ranges.clear();
    ranges.resize(rays.len(), 0.0);
    field.sphere_trace_batch(rays, ranges);
    let mut k = 0;
    for (b, slot) in beams.iter().zip(&mut out[first..]) {
        let n = b.rays.len();
        if !slot.is_nan() || k + n > ranges.len() {
            continue;
        }
        *slot = ranges[k..k + n].iter().copied().fold(b.max_m, f64::min) as f32;
        k += n;
    }
}

/// The mixture's numbers for one update.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BeamModel {
    pub sigma: f64,
    inv_sigma: f64,
    /// `z_hit / (sqrt(2π) σ)`: the hit term's peak density.
    hit_peak: f64,
    z_short: f64,
    z_rand: f64,
    lambda: f64,
    miss: f64,
}

impl BeamModel {
    pub fn new(params: &Params, sigma_scale: f64) -> Self {
        let total = params.z_hit + params.z_short + params.z_rand;
        let sigma = params.sigma_hit_m * sigma_scale;
        Self {
            sigma,
            inv_sigma: 1.0 / sigma,
            hit_peak: params.z_hit / total / (std::f64::consts::TAU.sqrt() * sigma),
            z_short: params.z_short / total,
            z_rand: params.z_rand / total,
            lambda: params.lambda_short,
            miss: params.miss_likelihood.max(1e-6),
        }
    }

    /// Likelihood of the beam's reading given the expected range, normalised
    /// so that a perfect reading is 1; always in (0, 1].
    #[inline]
    pub fn likelihood(&self, beam: &PreparedBeam, expected_m: f64) -> f64 {
        let max = beam.max_m;
        if !beam.hit {
            // No echo: right where the map has nothing within range (a soft
            // edge of two sigmas), a missed echo elsewhere.
            let s =
                ((expected_m - (max - 2.0 * self.sigma)) * 0.5 * self.inv_sigma).clamp(0.0, 1.0);
            return self.miss + (1.0 - self.miss) * s;
        }
        let r = beam.range_m;
        let e = (r - expected_m) * self.inv_sigma;
        // Beyond 9 sigmas the hit term is far below the random floor.
        let p_hit = if e.abs() < 9.0 {
            self.hit_peak * (-0.5 * e * e).exp()
        } else {
            0.0
        };
        let p_short = if r < expected_m && expected_m > 1e-3 {
            self.z_short * self.lambda * beam.short_exp / (1.0 - (-self.lambda * expected_m).exp())
        } else {
            0.0
        };
        let p_rand = self.z_rand / max;
        ((p_hit + p_short + p_rand) / (self.hit_peak + p_rand)).clamp(1e-12, 1.0)
    }
}

/// Which beams to skip: those that at least `skip_agree_fraction` of the
/// weight finds nearer than expected by `skip_margin_m`, the most agreed
/// first, at most `max_skip_fraction` of the beams. `expected` is
/// particle-major (`expected[i * beams.len() + j]`), `weights` normalised.
pub(crate) fn choose_skips(
    beams: &[PreparedBeam],
    expected: &[f32],
    weights: &[f64],
    params: &Params,
) -> Vec<bool> {
    let nb = beams.len();
    let mut near = vec![0.0f64; nb];
    for (i, w) in weights.iter().enumerate() {
        let row = &expected[i * nb..(i + 1) * nb];
        for (j, b) in beams.iter().enumerate() {
            if b.hit && b.range_m < row[j] as f64 - params.skip_margin_m {
                near[j] += w;
            }
        }
    }
    let mut candidates: Vec<(usize, f64)> = near
        .iter()
        .enumerate()
        .filter(|(_, &f)| f >= params.skip_agree_fraction)
        .map(|(j, &f)| (j, f))
        .collect();
    candidates.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let limit = (params.max_skip_fraction * nb as f64).floor() as usize;
    let mut skip = vec![false; nb];
    for (j, _) in candidates.into_iter().take(limit.min(nb.saturating_sub(1))) {
        skip[j] = true;
    }
    skip
}

/// The match of a scan at one pose, RHINO's distance filter applied: the
/// mean likelihood of its informative beams (those with an echo, or where
/// the map predicts one), leaving out every echo nearer than the map by more
/// than `short_margin_m`. Such an echo is what a visitor makes, however many
/// stand about the robot, so it says nothing about being lost; a robot that
/// is not where it believes shows in the echoes that are farther than the
/// map, or missing, or where the map has nothing. Beams with no echo where
/// the map has nothing say little either (open floor looks the same
/// everywhere) and are left out too. `None` when no beam was judged.
pub(crate) fn match_at(
    field: &DistanceField,
    cast: RayCast,
    model: &BeamModel,
    pose: &Pose,
    beams: &[PreparedBeam],
    short_margin_m: f64,
) -> Option<Match> {
    let (s, c) = pose.yaw.sin_cos();
    let (mut sum, mut judged, mut short) = (0.0, 0usize, 0usize);
    for b in beams {
        let r = expected_range(field, cast, pose.x, pose.y, s, c, b);
        if !b.hit && r >= b.max_m {
            continue;
        }
        if b.hit && b.range_m < r - short_margin_m {
            short += 1;
            continue;
        }
        sum += model.likelihood(b, r);
        judged += 1;
    }
    (judged > 0).then(|| Match {
        score: sum / judged as f64,
        judged,
        short,
    })
}

/// A scan's match at one pose ([`match_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Match {
    /// Mean normalised likelihood of the judged beams, in (0, 1].
    pub score: f64,
    /// Beams judged.
    pub judged: usize,
    /// Echoes left out as nearer than the map (visitors).
    pub short: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beam(range: f64, hit: bool) -> PreparedBeam {
        PreparedBeam {
            mount: [0.0, 0.0],
            rays: vec![[1.0, 0.0]],
            max_m: 2.0,
            range_m: range,
            hit,
            short_exp: (-Params::default().lambda_short * range).exp(),
        }
    }

    #[test]
    fn likelihood_shape() {
        let m = BeamModel::new(&Params::default(), 1.0);
        assert!((m.likelihood(&beam(1.0, true), 1.0) - 1.0).abs() < 1e-9);
        assert!(m.likelihood(&beam(1.0, true), 1.1) < 0.02);
        // Short readings (visitors) are likelier than long ones.
        assert!(m.likelihood(&beam(0.5, true), 1.0) > m.likelihood(&beam(1.5, true), 1.0));
        // No echo: fine with nothing in range, a miss otherwise.
        assert!((m.likelihood(&beam(2.0, false), 2.0) - 1.0).abs() < 1e-9);
        let miss = m.likelihood(&beam(2.0, false), 1.0);
        assert!(miss > 0.0 && miss < 0.1);
    }

    #[test]
    fn invalid_beams_are_dropped() {
        let good = Beam {
            bearing_rad: 0.0,
            mount_m: 0.2,
            range_m: 1.0,
            max_range_m: 2.0,
            hit: true,
        };
        let beams = [
            good,
            Beam {
                range_m: f64::NAN,
                ..good
            },
            Beam {
                max_range_m: 0.0,
                ..good
            },
            Beam {
                bearing_rad: f64::INFINITY,
                ..good
            },
            Beam {
                range_m: f64::NAN,
                hit: false,
                ..good
            },
        ];
        assert_eq!(prepare(&beams, &Params::default()).len(), 2);
    }
}
