//! Points, segments and polylines in the map frame (metres).

/// A point in the plane, metres, "map" frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

impl Point {
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    pub fn distance(self, other: Point) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
    /// The point a fraction `t` of the way to `other`.
    pub fn lerp(self, other: Point, t: f64) -> Point {
        Point::new(
            self.x + (other.x - self.x) * t,
            self.y + (other.y - self.y) * t,
        )
    }
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// Splits the segment `a -> b` into equal steps no longer than `spacing_m`:
/// the points after `a`, the last one exactly `b` (the seed's
/// "DividirTrayectoria", Fig 30). Empty when `a == b`.
///
/// ```
/// use guia_local_planner::geometry::{split_segment, Point};
/// let points = split_segment(Point::new(0.0, 0.0), Point::new(1.0, 0.0), 0.4);
/// assert_eq!(points.len(), 3); // steps of 1/3 m
/// assert_eq!(points[2], Point::new(1.0, 0.0));
/// ```
pub fn split_segment(a: Point, b: Point, spacing_m: f64) -> Vec<Point> {
    let length = a.distance(b);
    if length <= 1e-9 || spacing_m <= 0.0 {
        return Vec::new();
    }
    let steps = (length / spacing_m - 1e-9).ceil().max(1.0) as usize;
    (1..=steps)
        .map(|k| {
            if k == steps {
                b
            } else {
                a.lerp(b, k as f64 / steps as f64)
            }
        })
        .collect()
}

/// The point of the segment `a -> b` nearest `p`.
pub fn closest_on_segment(p: Point, a: Point, b: Point) -> Point {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let len2 = dx * dx + dy * dy;
    if len2 <= 1e-18 {
        return a;
    }
    a.lerp(
        b,
        (((p.x - a.x) * dx + (p.y - a.y) * dy) / len2).clamp(0.0, 1.0),
    )
}

/// The point of a polyline nearest `p` (None for an empty one; a single
/// point counts as one).
pub fn closest_on_polyline(p: Point, line: &[Point]) -> Option<Point> {
    match line {
        [] => None,
        [only] => Some(*only),
        _ => line
            .windows(2)
            .map(|w| closest_on_segment(p, w[0], w[1]))
            .map(|q| (p.distance(q), q))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, q)| q),
    }
}

/// Distance from `p` to a polyline (infinite for an empty one).
pub fn distance_to_polyline(p: Point, line: &[Point]) -> f64 {
    closest_on_polyline(p, line).map_or(f64::INFINITY, |q| p.distance(q))
}

/// Length of a polyline.
pub fn polyline_length(line: &[Point]) -> f64 {
    line.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// The first `length_m` of a polyline (all of it when shorter).
pub fn polyline_prefix(line: &[Point], length_m: f64) -> Vec<Point> {
    let mut out: Vec<Point> = line.iter().take(1).copied().collect();
    let mut left = length_m;
    for w in line.windows(2) {
        let d = w[0].distance(w[1]);
        if d >= left {
            if d > 0.0 {
                out.push(w[0].lerp(w[1], left / d));
            }
            return out;
        }
        left -= d;
        out.push(w[1]);
    }
    out
}

/// The point at distance `radius_m` from `from` towards `to`, or `to` when it
/// is nearer (the seed's "punto de corte" of the robot-to-goal line with the
/// search circle).
pub fn toward(from: Point, to: Point, radius_m: f64) -> Point {
    let d = from.distance(to);
    if d <= radius_m {
        to
    } else {
        from.lerp(to, radius_m / d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prefix_is_cut_at_its_length() {
        let line = [
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(1.0, 2.0),
        ];
        let cut = polyline_prefix(&line, 1.5);
        assert_eq!(cut.len(), 3);
        assert!(cut[2].distance(Point::new(1.0, 0.5)) < 1e-12);
        assert!((polyline_length(&cut) - 1.5).abs() < 1e-12);
        assert_eq!(polyline_prefix(&line, 10.0).len(), 3);
        assert_eq!(polyline_prefix(&line[..1], 1.0).len(), 1);
    }

    #[test]
    fn split_keeps_spacing_and_ends_on_the_waypoint() {
        let (a, b) = (Point::new(1.0, 1.0), Point::new(1.0, 3.0));
        let points = split_segment(a, b, 0.4);
        assert_eq!(points.len(), 5);
        assert_eq!(*points.last().unwrap(), b);
        let mut prev = a;
        for p in points {
            assert!((prev.distance(p) - 0.4).abs() < 1e-9);
            prev = p;
        }
        assert!(split_segment(a, a, 0.4).is_empty());
    }

    #[test]
    fn distances_and_cut_point() {
        let line = [
            Point::new(0.0, 0.0),
            Point::new(4.0, 0.0),
            Point::new(4.0, 4.0),
        ];
        assert!((distance_to_polyline(Point::new(2.0, 1.5), &line) - 1.5).abs() < 1e-12);
        assert!((distance_to_polyline(Point::new(5.0, 2.0), &line) - 1.0).abs() < 1e-12);
        assert!((polyline_length(&line) - 8.0).abs() < 1e-12);
        let cut = toward(Point::new(0.0, 0.0), Point::new(6.0, 8.0), 3.0);
        assert!((cut.x - 1.8).abs() < 1e-12 && (cut.y - 2.4).abs() < 1e-12);
        assert_eq!(
            toward(Point::new(0.0, 0.0), Point::new(1.0, 0.0), 3.0),
            Point::new(1.0, 0.0)
        );
    }
}
