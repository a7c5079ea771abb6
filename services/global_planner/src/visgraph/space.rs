//! The configuration space: convex polygons (ccw) in their free bounds,
//! a bounding-volume tree over them, and the segment and point tests on it.

use parry2d::bounding_volume::Aabb;
use parry2d::na::Point2;
use parry2d::partitioning::{Bvh, BvhBuildStrategy, BvhNode};

use guia_map::geom::{self, cross, Point};

/// Tolerance of the visibility test (metres): a segment may run this deep
/// along a polygon's boundary and still count as touching.
pub const TOUCH_TOL_M: f64 = 1e-9;

/// Convex polygons (counter-clockwise) and the free bounds: the configuration space.
pub struct Space {
    pub(super) pts: Vec<Point>,
    /// Polygon k is `pts[offsets[k]..offsets[k + 1]]`.
    pub(super) offsets: Vec<usize>,
    pub(super) boxes: Vec<(Point, Point)>,
    /// Bounding circle (centre, radius) of each polygon, for cheap angular culling.
    pub(super) circles: Vec<(Point, f64)>,
    /// Polygon k's edges of positive length: `edges[edge_off[k]..edge_off[k + 1]]`.
    pub(super) edges: Vec<Edge>,
    pub(super) edge_off: Vec<usize>,
    pub(super) bvh: Bvh,
    pub lo: Point,
    pub hi: Point,
}

pub(super) fn to_f32_box(lo: &Point, hi: &Point) -> Aabb {
    // Padded outwards so f32 rounding never prunes a polygon that touches.
    let pad = 1e-4 + 1e-6 * lo.coords.abs().max().max(hi.coords.abs().max());
    Aabb::new(
        Point2::new((lo.x - pad) as f32, (lo.y - pad) as f32),
        Point2::new((hi.x + pad) as f32, (hi.y + pad) as f32),
    )
}

impl Space {
    /// Builds the space from convex counter-clockwise polygons and the free bounds.
    pub fn new(polygons: &[Vec<Point>], lo: Point, hi: Point) -> Self {
        let mut pts = Vec::new();
        let mut offsets = vec![0];
        let mut boxes = Vec::new();
        for poly in polygons.iter().filter(|p| p.len() >= 3) {
            pts.extend_from_slice(poly);
            offsets.push(pts.len());
            boxes.push(guia_map::geom::bounds(poly));
        }
        let circles = boxes
            .iter()
            .enumerate()
            .map(|(k, (lo, hi))| {
                let c = Point::new((lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0);
                let r = pts[offsets[k]..offsets[k + 1]]
                    .iter()
                    .map(|p| (p - c).norm())
                    .fold(0.0, f64::max);
                (c, r)
            })
            .collect();
        let mut edges = Vec::new();
        let mut edge_off = vec![0];
        for k in 0..boxes.len() {
            let poly = &pts[offsets[k]..offsets[k + 1]];
            let n = poly.len();
            edges.extend((0..n).filter_map(|i| Edge::new(&poly[i], &poly[(i + 1) % n])));
            edge_off.push(edges.len());
        }
        let aabbs: Vec<Aabb> = boxes.iter().map(|(l, h)| to_f32_box(l, h)).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        Space {
            pts,
            offsets,
            boxes,
            circles,
            edges,
            edge_off,
            bvh,
            lo,
            hi,
        }
    }

    /// Number of polygons.
    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    /// True when there are no polygons.
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// Polygon k's vertices.
    pub fn polygon(&self, k: usize) -> &[Point] {
        &self.pts[self.offsets[k]..self.offsets[k + 1]]
    }

    /// True when a piece of segment ab of positive length lies inside
    /// polygon k shrunk by the tolerance (Cyrus-Beck clip).
    pub fn crosses_interior(&self, k: usize, a: &Point, b: &Point) -> bool {
        let d = b - a;
        let (mut t_in, mut t_out) = (0.0_f64, 1.0_f64);
        for e in &self.edges[self.edge_off[k]..self.edge_off[k + 1]] {
            // Inside the shrunk half-plane: n . p < c - tol.
            let num = e.c - TOUCH_TOL_M - (e.nx * a.x + e.ny * a.y);
            let den = e.nx * d.x + e.ny * d.y;
            if den.abs() < 1e-15 {
                if num <= 0.0 {
                    return false;
                }
            } else if den > 0.0 {
                t_out = t_out.min(num / den);
            } else {
                t_in = t_in.max(num / den);
            }
            if t_in >= t_out {
                return false;
            }
        }
        t_in < t_out
    }

    /// True when p lies in the free bounds (closed).
    pub fn in_bounds(&self, p: &Point) -> bool {
        p.x >= self.lo.x && p.x <= self.hi.x && p.y >= self.lo.y && p.y <= self.hi.y
    }

    /// The polygon p is strictly inside (deeper than `TOUCH_TOL_M`), if any.
    pub fn containing(&self, p: &Point, skip: Option<usize>) -> Option<usize> {
        let q = to_f32_box(p, p);
        let found = self.bvh.intersect_aabb(&q).map(|k| k as usize).find(|&k| {
            Some(k) != skip && {
                let (lo, hi) = self.boxes[k];
                p.x > lo.x
                    && p.x < hi.x
                    && p.y > lo.y
                    && p.y < hi.y
                    && strictly_inside(p, self.polygon(k))
            }
        });
        found
    }

    /// The nearest free point (in bounds, inside no polygon) within `limit`
    /// of `p`, or `None`: the nearest point of each edge of the polygons
    /// about `p`, stepped out by a millimetre, and the first free point of
    /// 32 rays from `p` (for where polygons overlap) in 1 cm steps.
    pub fn nearest_free(&self, p: &Point, limit: f64) -> Option<Point> {
        const OUT_M: f64 = 1e-3;
        let free = |q: &Point| self.in_bounds(q) && self.containing(q, None).is_none();
        if !(limit.is_finite() && limit > 0.0) {
            return free(p).then_some(*p);
        }
        let mut best: Option<(f64, Point)> = None;
        let mut offer = |q: Point| {
            let d = (q - p).norm();
            if d <= limit + OUT_M && best.is_none_or(|(bd, _)| d < bd) && free(&q) {
                best = Some((d, q));
            }
        };
        let reach = to_f32_box(
            &Point::new(p.x - limit, p.y - limit),
            &Point::new(p.x + limit, p.y + limit),
        );
        for k in self.bvh.intersect_aabb(&reach).map(|k| k as usize) {
            let poly = self.polygon(k);
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                if let Some(e) = Edge::new(&a, &b) {
                    let ab = b - a;
                    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                    let q = a + ab * t;
                    offer(Point::new(q.x + e.nx * OUT_M, q.y + e.ny * OUT_M));
                }
            }
        }
        let steps = (limit / 0.01).ceil() as usize;
        for i in 0..32 {
            let (sin, cos) = (i as f64 * std::f64::consts::TAU / 32.0).sin_cos();
            if let Some(q) = (1..=steps)
                .map(|j| {
                    let r = limit * j as f64 / steps as f64;
                    Point::new(p.x + r * cos, p.y + r * sin)
                })
                .find(|q| free(q))
            {
                offer(q);
            }
        }
        best.map(|(_, q)| q)
    }

    /// True when the segment ab crosses no polygon's interior.
    pub fn segment_clear(&self, a: &Point, b: &Point) -> bool {
        let (lo, hi) = (
            Point::new(a.x.min(b.x), a.y.min(b.y)),
            Point::new(a.x.max(b.x), a.y.max(b.y)),
        );
        let d = b - a;
        let inv = (1.0 / d.x, 1.0 / d.y);
        let check = |node: &BvhNode| {
            let (mins, maxs) = (node.mins(), node.maxs());
            if f64::from(mins.x) > hi.x
                || f64::from(maxs.x) < lo.x
                || f64::from(mins.y) > hi.y
                || f64::from(maxs.y) < lo.y
            {
                return false;
            }
            let lo = Point::new(f64::from(mins.x), f64::from(mins.y));
            let hi = Point::new(f64::from(maxs.x), f64::from(maxs.y));
            geom::segment_meets_box(a, inv, &lo, &hi)
        };
        for k in self.bvh.leaves(check) {
            let k = k as usize;
            if self.crosses_interior(k, a, b) {
                return false;
            }
        }
        true
    }
}

/// True when p is inside the convex ccw polygon, deeper than the tolerance.
pub(super) fn strictly_inside(p: &Point, poly: &[Point]) -> bool {
    let n = poly.len();
    (0..n).all(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let len = (b - a).norm();
        len > 0.0 && cross(&a, &b, p) > TOUCH_TOL_M * len
    })
}

/// The line of a ccw polygon edge: outward unit normal n and n . p = c on it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Edge {
    pub(super) nx: f64,
    pub(super) ny: f64,
    pub(super) c: f64,
}

impl Edge {
    /// The edge from e0 to e1; `None` when it has no length.
    pub(super) fn new(e0: &Point, e1: &Point) -> Option<Edge> {
        let edge = e1 - e0;
        let len = edge.norm();
        (len > 0.0).then(|| {
            let (nx, ny) = (edge.y / len, -edge.x / len);
            Edge {
                nx,
                ny,
                c: nx * e0.x + ny * e0.y,
            }
        })
    }
}
