//! The motion model: AMCL's differential odometry model (Probabilistic
//! Robotics, table 5.6). The odometry step between two odom poses is split
//! into a first rotation, a translation and a second rotation, and each
//! particle moves by a noisy copy of the three, with variances
//! `alpha1 rot² + alpha2 trans²` (rotations) and
//! `alpha3 trans² + alpha4 (rot1² + rot2²)` (translation).

use crate::pose::{angle_diff, normalize_angle, Pose};
use rand::Rng;
use std::f64::consts::PI;

/// The noise of the model (see [`crate::Params`] `alpha1..alpha4`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionNoise {
    /// Rotation noise from rotation.
    pub alpha1: f64,
    /// Rotation noise from translation.
    pub alpha2: f64,
    /// Translation noise from translation.
    pub alpha3: f64,
    /// Translation noise from rotation.
    pub alpha4: f64,
}

/// An odometry step decomposed as (rot1, trans, rot2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomStep {
    /// Turn towards the direction of travel, radians.
    pub rot1: f64,
    /// Distance travelled, metres (negative when driving backwards).
    pub trans: f64,
    /// Turn after the travel, radians.
    pub rot2: f64,
}

impl OdomStep {
    /// The step from odom pose `from` to odom pose `to`. Backward motion
    /// (travel direction behind the robot) gives a negative `trans` and
    /// small rotations, so the noise stays sane.
    pub fn between(from: &Pose, to: &Pose) -> OdomStep {
        let (dx, dy) = (to.x - from.x, to.y - from.y);
        let trans = dx.hypot(dy);
        let dyaw = angle_diff(to.yaw, from.yaw);
        if trans < 1e-4 {
            return OdomStep {
                rot1: 0.0,
                trans: 0.0,
                rot2: dyaw,
            };
        }
        let mut rot1 = angle_diff(dy.atan2(dx), from.yaw);
        let mut signed = trans;
        if rot1.abs() > PI / 2.0 {
            rot1 = normalize_angle(rot1 + PI);
            signed = -trans;
        }
        OdomStep {
            rot1,
            trans: signed,
            rot2: angle_diff(dyaw, rot1),
        }
    }
}

/// Odometry self-calibration factors of one particle: the systematic errors
/// (UMBmark's E_d and E_b) as small corrections, 0 for a nominal robot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdomCalibration {
    /// Right over left wheel diameter, less 1 (E_d - 1): the wheels' true
    /// increments are the measured ones times `1 - d/2` (left) and `1 + d/2`
    /// (right).
    pub wheel_ratio: f64,
    /// True over nominal wheelbase, less 1 (E_b - 1).
    pub wheelbase: f64,
}

impl OdomCalibration {
    /// The odometry step `step` as the wheels really moved: the wheel
    /// increments recovered with the nominal `wheelbase_m`, re-integrated
    /// with these factors. The change of heading becomes
    /// `(dyaw + d trans / b) / (1 + e)`, shared between the two rotations;
    /// the translation changes by a negligible `d dyaw b / 4`, left out.
    pub fn correct(&self, step: &OdomStep, wheelbase_m: f64) -> OdomStep {
        let k = 1.0 / (1.0 + self.wheelbase);
        let turn = 0.5 * self.wheel_ratio * step.trans / wheelbase_m * k;
        OdomStep {
            rot1: step.rot1 * k + turn,
            trans: step.trans,
            rot2: step.rot2 * k + turn,
        }
    }
}

/// Standard normal samples by Marsaglia's polar method, which makes them
/// in pairs (no trigonometry); the second of a pair is kept for the next.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Normal {
    spare: Option<f64>,
}

impl Normal {
    /// One standard normal sample.
    pub fn sample<R: Rng>(&mut self, rng: &mut R) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        loop {
            let u = 2.0 * rng.gen::<f64>() - 1.0;
            let v = 2.0 * rng.gen::<f64>() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let m = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * m);
                return u * m;
            }
        }
    }
}

/// A standard normal sample.
pub(crate) fn gaussian<R: Rng>(rng: &mut R) -> f64 {
    Normal::default().sample(rng)
}

/// Moves `pose` by a noisy copy of `step`.
pub fn sample_motion<R: Rng>(
    pose: &Pose,
    step: &OdomStep,
    noise: &MotionNoise,
    rng: &mut R,
) -> Pose {
    let (r1, t, r2) = (step.rot1, step.trans, step.rot2);
    let var_r1 = noise.alpha1 * r1 * r1 + noise.alpha2 * t * t;
    let var_t = noise.alpha3 * t * t + noise.alpha4 * (r1 * r1 + r2 * r2);
    let var_r2 = noise.alpha1 * r2 * r2 + noise.alpha2 * t * t;
    let mut normal = Normal::default();
    let r1h = r1 + var_r1.sqrt() * normal.sample(rng);
    let th = t + var_t.sqrt() * normal.sample(rng);
    let r2h = r2 + var_r2.sqrt() * normal.sample(rng);
    let heading = pose.yaw + r1h;
    let (sh, ch) = heading.sin_cos();
    Pose {
        x: pose.x + th * ch,
        y: pose.y + th * sh,
        yaw: normalize_angle(heading + r2h),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn noiseless_step_reproduces_the_odometry() {
        let zero = MotionNoise {
            alpha1: 0.0,
            alpha2: 0.0,
            alpha3: 0.0,
            alpha4: 0.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (a, b) in [
            (Pose::new(0.0, 0.0, 0.3), Pose::new(0.4, 0.2, 0.9)),
            (Pose::new(1.0, 1.0, 0.0), Pose::new(0.7, 1.0, 0.1)), // backwards
            (Pose::new(1.0, 1.0, 3.0), Pose::new(1.0, 1.0, -3.0)), // in place
        ] {
            let step = OdomStep::between(&a, &b);
            // Applied to a particle elsewhere: the same relative motion.
            let p = Pose::new(5.0, -2.0, 1.2);
            let q = sample_motion(&p, &step, &zero, &mut rng);
            let want = p.compose(&a.between(&b));
            assert!(q.distance(&want) < 1e-9, "{q:?} vs {want:?}");
            assert!(angle_diff(q.yaw, want.yaw).abs() < 1e-9);
        }
    }

    #[test]
    fn noise_grows_with_travel() {
        let noise = MotionNoise {
            alpha1: 0.05,
            alpha2: 0.02,
            alpha3: 0.02,
            alpha4: 0.02,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let step = OdomStep::between(&Pose::default(), &Pose::new(1.0, 0.0, 0.0));
        let n = 4000;
        // Distance travelled: 1 m, standard deviation sqrt(alpha3) m.
        let xs: Vec<f64> = (0..n)
            .map(|_| {
                let q = sample_motion(&Pose::default(), &step, &noise, &mut rng);
                q.x.hypot(q.y)
            })
            .collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let std = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!((mean - 1.0).abs() < 0.01);
        assert!((std - 0.02f64.sqrt()).abs() < 0.02, "{std}");
    }
}
