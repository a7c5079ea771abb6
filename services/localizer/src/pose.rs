//! Planar poses (x, y, yaw) and their algebra: composition, inverse, and the
//! relative pose between two.

use std::f64::consts::PI;

/// A planar pose: position in metres, heading in radians (counter-clockwise
/// from +x). As a transform `a_from_b` it maps points of frame b into frame a.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x in metres.
    pub x: f64,
    /// y in metres.
    pub y: f64,
    /// Heading in radians.
    pub yaw: f64,
}

impl Pose {
    /// A pose from its parts; the yaw is kept as given.
    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self { x, y, yaw }
    }

    /// `self ∘ other`: the pose `other`, given in the frame of `self`,
    /// expressed in the frame `self` is given in.
    pub fn compose(&self, other: &Pose) -> Pose {
        let (s, c) = self.yaw.sin_cos();
        Pose {
            x: self.x + c * other.x - s * other.y,
            y: self.y + s * other.x + c * other.y,
            yaw: normalize_angle(self.yaw + other.yaw),
        }
    }

    /// The inverse transform: `p.compose(&p.inverse())` is the identity.
    pub fn inverse(&self) -> Pose {
        let (s, c) = self.yaw.sin_cos();
        Pose {
            x: -(c * self.x + s * self.y),
            y: -(-s * self.x + c * self.y),
            yaw: normalize_angle(-self.yaw),
        }
    }

    /// The pose of `other` seen from `self`: `self⁻¹ ∘ other`, so that
    /// `self.compose(&self.between(other)) == other`.
    pub fn between(&self, other: &Pose) -> Pose {
        self.inverse().compose(other)
    }

    /// A point given in this pose's frame, in the outer frame.
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        [self.x + c * p[0] - s * p[1], self.y + s * p[0] + c * p[1]]
    }

    /// Distance between the positions of two poses, in metres.
    pub fn distance(&self, other: &Pose) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    /// True when x, y and yaw are all finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }
}

/// An angle brought into (-π, π].
pub fn normalize_angle(a: f64) -> f64 {
    // Most angles are at most one turn out: no division for them.
    if a > -PI && a <= PI {
        return a;
    }
    if a > PI && a <= 3.0 * PI {
        return a - 2.0 * PI;
    }
    if a <= -PI && a > -3.0 * PI {
        return a + 2.0 * PI;
    }
    if !a.is_finite() {
        return a;
    }
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// The signed smallest difference `a - b`, in (-π, π].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    normalize_angle(a - b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Pose, b: &Pose) -> bool {
        (a.x - b.x).abs() < 1e-12
            && (a.y - b.y).abs() < 1e-12
            && angle_diff(a.yaw, b.yaw).abs() < 1e-12
    }

    #[test]
    fn compose_inverse_between() {
        let a = Pose::new(1.0, 2.0, 0.7);
        let b = Pose::new(-0.5, 3.0, -2.9);
        assert!(close(&a.compose(&a.inverse()), &Pose::default()));
        assert!(close(&a.compose(&a.between(&b)), &b));
        let p = Pose::new(1.0, 0.0, 0.0);
        let q = Pose::new(0.0, 0.0, PI / 2.0).compose(&p);
        assert!(close(&q, &Pose::new(0.0, 1.0, PI / 2.0)));
    }

    #[test]
    fn angles_wrap() {
        assert!((normalize_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((normalize_angle(-PI) - PI).abs() < 1e-12);
        assert!((angle_diff(0.1, 2.0 * PI - 0.1) - 0.2).abs() < 1e-12);
    }
}
