//! The base's odometry frame and the map. The base drives and senses in its
//! own frame `odom`; the planner works on the map. `localizer/pose` gives the
//! map pose and the odometry pose of one instant, and so the map-from-odom
//! transform: sensed obstacles come up through it, setpoints go down through
//! its inverse.

use guia_local_planner::geometry::Point;

/// A planar rigid transform (or a pose): rotate by `yaw`, then move by `(x, y)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

impl Rigid {
    pub const IDENTITY: Rigid = Rigid {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };

    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self { x, y, yaw }
    }

    /// `self * other`.
    pub fn compose(self, other: Rigid) -> Rigid {
        let p = self.apply(Point::new(other.x, other.y));
        Rigid::new(p.x, p.y, wrap(self.yaw + other.yaw))
    }

    pub fn inverse(self) -> Rigid {
        let (s, c) = self.yaw.sin_cos();
        Rigid::new(
            -(c * self.x + s * self.y),
            s * self.x - c * self.y,
            wrap(-self.yaw),
        )
    }

    /// A point of the source frame in the target frame.
    pub fn apply(self, p: Point) -> Point {
        let (s, c) = self.yaw.sin_cos();
        Point::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }

    /// How far apart `self` and `other` put the target-frame point `at` (both
    /// map from the same source frame): the shift under the base's queue.
    pub fn shift_at(self, other: Rigid, at: Point) -> f64 {
        let source = other.inverse().apply(at);
        self.apply(source).distance(at)
    }
}

fn wrap(a: f64) -> f64 {
    a.sin().atan2(a.cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Point, b: Point) -> bool {
        a.distance(b) < 1e-9
    }

    #[test]
    fn inverse_undoes_and_compose_chains() {
        let t = Rigid::new(1.0, -2.0, 0.7);
        let p = Point::new(0.3, 4.0);
        assert!(close(t.inverse().apply(t.apply(p)), p));
        let u = Rigid::new(-0.5, 0.25, -2.9);
        assert!(close(t.compose(u).apply(p), t.apply(u.apply(p))));
        assert!(close(t.compose(t.inverse()).apply(p), p));
    }

    #[test]
    fn map_from_odom_puts_the_odometry_pose_on_the_map_pose() {
        // The map pose (5, 1, 90 deg) and the odometry pose (4.9, 1.2, 80 deg).
        let map = Rigid::new(5.0, 1.0, 90f64.to_radians());
        let odom = Rigid::new(4.9, 1.2, 80f64.to_radians());
        let t = map.compose(odom.inverse());
        assert!(close(
            t.apply(Point::new(odom.x, odom.y)),
            Point::new(5.0, 1.0)
        ));
        assert!((wrap(t.yaw + odom.yaw) - map.yaw).abs() < 1e-9);
    }

    #[test]
    fn shift_at_measures_the_correction_where_the_robot_is() {
        let a = Rigid::IDENTITY;
        assert!(a.shift_at(a, Point::new(3.0, 3.0)) < 1e-12);
        let moved = Rigid::new(0.03, -0.04, 0.0);
        assert!((moved.shift_at(a, Point::new(10.0, 0.0)) - 0.05).abs() < 1e-9);
        // A small turn about the origin shifts far points more.
        let turned = Rigid::new(0.0, 0.0, 0.01);
        assert!((turned.shift_at(a, Point::new(10.0, 0.0)) - 0.1).abs() < 1e-3);
    }
}
