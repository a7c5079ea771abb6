//! The reduced visibility graph over convex inflated polygons (seed 4.3.4.3)
//! and its queries.
//!
//! Nodes are the polygon vertices that lie in the free bounds and strictly
//! inside no other polygon. Edges join nodes that see each other and are
//! tangent at both ends (a shortest path only bends around a vertex, never
//! through one it could cut): both neighbours of each end lie on one side
//! of the line. A segment is blocked when it crosses the interior of a
//! polygon; touching an edge or a vertex is allowed. The free bounds are a
//! rectangle (convex), so a segment between two points inside stays inside.
//!
//! Work per vertex is local: polygons are discovered in growing squares
//! around it (parry2d's BVH answers the square and segment queries), and the
//! search stops once the angular sectors of discovered polygons cover every
//! direction an edge may leave in; everything further is hidden behind them.

use parry2d::bounding_volume::Aabb;
use parry2d::na::Point2;
use parry2d::partitioning::{Bvh, BvhBuildStrategy, BvhNode};

use guia_map::geom::{cross, Point};

/// Tolerance of the visibility test (metres): a segment may run this deep
/// along a polygon's boundary and still count as touching.
pub const TOUCH_TOL_M: f64 = 1e-9;
const ANGLE_EPS: f64 = 1e-9;

/// Convex polygons (counter-clockwise) and the free bounds: the configuration space.
pub struct Space {
    pts: Vec<Point>,
    /// Polygon k is `pts[offsets[k]..offsets[k + 1]]`.
    offsets: Vec<usize>,
    boxes: Vec<(Point, Point)>,
    /// Bounding circle (centre, radius) of each polygon, for cheap angular culling.
    circles: Vec<(Point, f64)>,
    bvh: Bvh,
    pub lo: Point,
    pub hi: Point,
}

fn to_f32_box(lo: &Point, hi: &Point) -> Aabb {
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
        let aabbs: Vec<Aabb> = boxes.iter().map(|(l, h)| to_f32_box(l, h)).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        Space {
            pts,
            offsets,
            boxes,
            circles,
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
            slab_hit(a, inv, &mins, &maxs)
        };
        for k in self.bvh.leaves(check) {
            let k = k as usize;
            if crosses_interior(a, b, self.polygon(k)) {
                return false;
            }
        }
        true
    }
}

fn slab_hit(a: &Point, inv: (f64, f64), mins: &Point2<f32>, maxs: &Point2<f32>) -> bool {
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (o, iv, lo, hi) in [(a.x, inv.0, mins.x, maxs.x), (a.y, inv.1, mins.y, maxs.y)] {
        let (lo, hi) = (f64::from(lo), f64::from(hi));
        if iv.is_infinite() {
            if o < lo || o > hi {
                return false;
            }
            continue;
        }
        let (mut e0, mut e1) = ((lo - o) * iv, (hi - o) * iv);
        if e0 > e1 {
            std::mem::swap(&mut e0, &mut e1);
        }
        t0 = t0.max(e0);
        t1 = t1.min(e1);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// True when p is inside the convex ccw polygon, deeper than the tolerance.
fn strictly_inside(p: &Point, poly: &[Point]) -> bool {
    let n = poly.len();
    (0..n).all(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let len = (b - a).norm();
        len > 0.0 && cross(&a, &b, p) > TOUCH_TOL_M * len
    })
}

/// Cyrus-Beck clip of segment ab against the convex ccw polygon shrunk by
/// the tolerance: true when a piece of positive length lies inside.
pub fn crosses_interior(a: &Point, b: &Point, poly: &[Point]) -> bool {
    let d = b - a;
    let (mut t_in, mut t_out) = (0.0_f64, 1.0_f64);
    let n = poly.len();
    for i in 0..n {
        let (e0, e1) = (poly[i], poly[(i + 1) % n]);
        let edge = e1 - e0;
        let len = edge.norm();
        if len == 0.0 {
            continue;
        }
        // Outward unit normal of a ccw edge.
        let nx = edge.y / len;
        let ny = -edge.x / len;
        // Inside the shrunk half-plane: n . (p - e0) < -tol.
        let num = -(nx * (a.x - e0.x) + ny * (a.y - e0.y)) - TOUCH_TOL_M;
        let den = nx * d.x + ny * d.y;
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

/// A graph node: a polygon vertex and its neighbours on that polygon.
#[derive(Debug, Clone, Copy)]
struct Node {
    p: Point,
    prev: Point,
    next: Point,
    poly: u32,
}

/// The visibility graph for one configuration space, built once and queried many times.
pub struct VisGraph {
    pub space: Space,
    nodes: Vec<Node>,
    /// Nodes of polygon k: `poly_nodes[poly_off[k]..poly_off[k + 1]]`.
    poly_off: Vec<usize>,
    poly_nodes: Vec<u32>,
    /// CSR adjacency.
    adj_off: Vec<usize>,
    adj: Vec<(u32, f64)>,
    r0: f64,
}

/// Pseudo-angles: the "diamond angle", monotonic in the true angle, period 4,
/// and `pseudo(-v) = pseudo(v) + 2`; no trigonometry in the inner loops.
const PERIOD: f64 = 4.0;
/// Angular buckets of the shadow map.
const BUCKETS: usize = 512;
const BW: f64 = PERIOD / BUCKETS as f64;

#[inline]
fn pseudo(x: f64, y: f64) -> f64 {
    if y >= 0.0 {
        if x >= 0.0 {
            y / (x + y)
        } else {
            1.0 - x / (-x + y)
        }
    } else if x < 0.0 {
        2.0 - y / (-x - y)
    } else {
        3.0 + x / (x - y)
    }
}

/// `a` into [0, PERIOD), for `a` within a few periods (no fmod).
#[inline]
fn wrap(mut a: f64) -> f64 {
    while a < 0.0 {
        a += PERIOD;
    }
    while a >= PERIOD {
        a -= PERIOD;
    }
    a
}

#[inline]
fn bucket(a: f64) -> usize {
    ((a / BW).floor() as i64).rem_euclid(BUCKETS as i64) as usize
}

/// Reusable buffers of one visibility search. `shadow[b]` is the smallest
/// far distance of a discovered polygon whose angular sector strictly
/// contains bucket b: everything in that bucket beyond it is hidden.
struct Scratch {
    stamp: Vec<u32>,
    epoch: u32,
    shadow: Vec<f64>,
}

impl Default for Scratch {
    fn default() -> Self {
        Scratch {
            stamp: Vec::new(),
            epoch: 0,
            shadow: vec![f64::INFINITY; BUCKETS],
        }
    }
}

/// A convex polygon as seen from a point: pseudo-angle span and distances.
#[derive(Debug, Clone, Copy)]
struct Sector {
    start: f64,
    width: f64,
    min_dist: f64,
    max_dist: f64,
}

impl Scratch {
    fn reset(&mut self, polys: usize) {
        if self.stamp.len() != polys {
            self.stamp = vec![0; polys];
            self.epoch = 0;
        }
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.epoch = 1;
        }
        self.shadow.iter_mut().for_each(|s| *s = f64::INFINITY);
    }

    /// Marks the buckets lying strictly inside the sector.
    fn cast(&mut self, s: &Sector) {
        let lo = s.start + ANGLE_EPS;
        let hi = s.start + s.width - ANGLE_EPS;
        let b0 = (lo / BW).ceil() as i64;
        let b1 = (hi / BW).floor() as i64 - 1;
        for b in b0..=b1 {
            let slot = &mut self.shadow[b.rem_euclid(BUCKETS as i64) as usize];
            *slot = slot.min(s.max_dist);
        }
    }

    /// True when every bucket the span touches is shadowed nearer than `dist`.
    fn span_hidden(&self, start: f64, width: f64, dist: f64) -> bool {
        let b0 = (start / BW).floor() as i64;
        let b1 = ((start + width) / BW).floor() as i64;
        (b0..=b1).all(|b| self.shadow[b.rem_euclid(BUCKETS as i64) as usize] < dist)
    }

    /// True when every cone is shadowed within `r`.
    fn covered(&self, cones: &[(f64, f64)], r: f64) -> bool {
        cones.iter().all(|&(start, width)| {
            let b0 = (start / BW).floor() as i64;
            let b1 = ((start + width) / BW).floor() as i64;
            (b0..=b1).all(|b| self.shadow[b.rem_euclid(BUCKETS as i64) as usize] <= r)
        })
    }
}

/// Where an edge may leave from: a vertex (tangent cones) or a free point (any direction).
#[derive(Clone, Copy)]
enum Source {
    Vertex {
        index: u32,
        prev: Point,
        next: Point,
    },
    Point,
}

/// Both neighbours of `at` on one side of the line at -> other (or on it).
#[inline]
fn tangent(at: &Point, prev: &Point, next: &Point, other: &Point) -> bool {
    let c1 = cross(at, other, prev);
    let c2 = cross(at, other, next);
    !((c1 > 1e-12 && c2 < -1e-12) || (c1 < -1e-12 && c2 > 1e-12))
}

impl VisGraph {
    /// Builds the graph (nodes, then each node's visible tangent neighbours)
    /// on every core.
    pub fn build(space: Space) -> Self {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        Self::build_with_threads(space, cores)
    }

    /// Builds the graph on `threads` threads (1: in the calling thread's order, same result).
    pub fn build_with_threads(space: Space, threads: usize) -> Self {
        let mut nodes = Vec::new();
        let mut poly_off = vec![0];
        let mut poly_nodes = Vec::new();
        for k in 0..space.len() {
            let poly = space.polygon(k);
            let n = poly.len();
            for i in 0..n {
                let (prev, p, next) = (poly[(i + n - 1) % n], poly[i], poly[(i + 1) % n]);
                if cross(&prev, &p, &next) <= 1e-12 {
                    continue; // straight: never a bend of a shortest path
                }
                if !space.in_bounds(&p) || space.containing(&p, Some(k)).is_some() {
                    continue;
                }
                poly_nodes.push(nodes.len() as u32);
                nodes.push(Node {
                    p,
                    prev,
                    next,
                    poly: k as u32,
                });
            }
            poly_off.push(poly_nodes.len());
        }
        let r0 = initial_radius(&space);
        let mut graph = VisGraph {
            space,
            nodes,
            poly_off,
            poly_nodes,
            adj_off: Vec::new(),
            adj: Vec::new(),
            r0,
        };
        // Each node's search is independent: split them over the cores
        // (interleaved, since low indices look at more candidates).
        let n = graph.nodes.len();
        let threads = if n < 512 { 1 } else { threads.clamp(1, 8) };
        let found: Vec<Vec<(u32, u32)>> = std::thread::scope(|scope| {
            let graph = &graph;
            let workers: Vec<_> = (0..threads)
                .map(|t| {
                    scope.spawn(move || {
                        let mut scratch = Scratch::default();
                        let mut seen = Vec::new();
                        let mut pairs = Vec::new();
                        for u in (t..n).step_by(threads) {
                            let node = graph.nodes[u];
                            seen.clear();
                            let source = Source::Vertex {
                                index: u as u32,
                                prev: node.prev,
                                next: node.next,
                            };
                            graph.visible(&node.p, source, &mut scratch, &mut seen);
                            pairs.extend(seen.iter().map(|&w| (u as u32, w)));
                        }
                        pairs
                    })
                })
                .collect();
            workers
                .into_iter()
                .map(|w| match w.join() {
                    Ok(pairs) => pairs,
                    Err(panic) => std::panic::resume_unwind(panic),
                })
                .collect()
        });
        let mut lists: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        for (u, w) in found.into_iter().flatten() {
            let dist = (graph.nodes[w as usize].p - graph.nodes[u as usize].p).norm();
            lists[u as usize].push((w, dist));
            lists[w as usize].push((u, dist));
        }
        let mut adj_off = Vec::with_capacity(lists.len() + 1);
        adj_off.push(0);
        let mut adj = Vec::new();
        for l in lists {
            adj.extend(l);
            adj_off.push(adj.len());
        }
        graph.adj_off = adj_off;
        graph.adj = adj;
        graph
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.adj.len() / 2
    }

    /// Node i's position.
    pub fn node(&self, i: usize) -> Point {
        self.nodes[i].p
    }

    /// Node i's neighbours and edge lengths.
    pub fn neighbours(&self, i: usize) -> &[(u32, f64)] {
        &self.adj[self.adj_off[i]..self.adj_off[i + 1]]
    }

    /// Nodes visible from a free point (tangent at the node's end).
    pub fn visible_from_point(&self, p: &Point) -> Vec<u32> {
        let mut scratch = Scratch::default();
        let mut out = Vec::new();
        self.visible(p, Source::Point, &mut scratch, &mut out);
        out
    }

    /// Pushes onto `out` the nodes that `src` sees along edges tangent at
    /// both ends; from a vertex only nodes with a higher index (each pair once).
    fn visible(&self, src: &Point, source: Source, scratch: &mut Scratch, out: &mut Vec<u32>) {
        scratch.reset(self.space.len());
        let epoch = scratch.epoch;
        let cones = cones_of(src, &source);
        let (own_poly, min_index) = match source {
            Source::Vertex { index, .. } => {
                (Some(self.nodes[index as usize].poly as usize), index + 1)
            }
            Source::Point => (None, 0),
        };
        let extent = (self.space.hi - self.space.lo).norm().max(1.0) + self.r0;
        let mut r = self.r0;
        let mut fresh: Vec<(f64, usize)> = Vec::new();
        let mut open: Vec<(usize, Option<Sector>)> = Vec::new();
        loop {
            let half = Point::new(r, r);
            let q = to_f32_box(&(src - half.coords), &(src + half.coords));
            fresh.clear();
            for k in self.space.bvh.intersect_aabb(&q) {
                let k = k as usize;
                if scratch.stamp[k] != epoch {
                    scratch.stamp[k] = epoch;
                    fresh.push(((self.space.circles[k].0 - src).norm_squared(), k));
                }
            }
            // Nearest first, so near polygons shadow far ones before those are looked at.
            fresh.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
            open.clear();
            for &(_, k) in &fresh {
                if Some(k) == own_poly {
                    open.push((k, None));
                    continue;
                }
                if self.circle_culled(src, k, &cones, scratch) {
                    // Outside every cone an edge may leave in (its shadow falls where no
                    // candidate is looked for), or wholly behind nearer polygons.
                    continue;
                }
                let sector = sector_of(src, self.space.polygon(k));
                if let Some(s) = &sector {
                    scratch.cast(s);
                }
                open.push((k, sector));
            }
            for &(k, sector) in &open {
                if let Some(s) = sector {
                    if scratch.span_hidden(s.start, s.width, s.min_dist) {
                        continue;
                    }
                }
                for &w in &self.poly_nodes[self.poly_off[k]..self.poly_off[k + 1]] {
                    if w < min_index {
                        continue;
                    }
                    let node = &self.nodes[w as usize];
                    if let Source::Vertex { prev, next, .. } = source {
                        if !tangent(src, &prev, &next, &node.p) {
                            continue;
                        }
                    }
                    if !tangent(&node.p, &node.prev, &node.next, src) {
                        continue;
                    }
                    let d = node.p - src;
                    let rho = d.norm();
                    if rho == 0.0 {
                        continue;
                    }
                    if scratch.shadow[bucket(pseudo(d.x, d.y))] < rho {
                        continue;
                    }
                    if self.space.segment_clear(src, &node.p) {
                        out.push(w);
                    }
                }
            }
            if r >= extent || scratch.covered(&cones, r) {
                break;
            }
            r *= 2.0;
        }
    }
}

impl VisGraph {
    /// True when polygon k's bounding circle, seen from `src`, misses every
    /// cone or lies wholly in nearer shadow.
    fn circle_culled(
        &self,
        src: &Point,
        k: usize,
        cones: &[(f64, f64)],
        scratch: &Scratch,
    ) -> bool {
        let (c, rad) = self.space.circles[k];
        let v = c - src;
        let d = v.norm();
        if d <= rad * 1.000001 + 1e-9 {
            return false;
        }
        let (sin, cos) = (rad / d, (d * d - rad * rad).sqrt() / d);
        let (ux, uy) = (v.x / d, v.y / d);
        // Tangent directions of the circle: u rotated by -alpha and +alpha.
        let a = pseudo(ux * cos + uy * sin, uy * cos - ux * sin);
        let b = pseudo(ux * cos - uy * sin, uy * cos + ux * sin);
        let width = wrap(b - a);
        let margin = 1e-6;
        let meets = |&(start, w): &(f64, f64)| {
            w >= PERIOD - margin
                || wrap(start - a) <= width + margin
                || wrap(a - start) <= w + margin
        };
        !cones.iter().any(meets) || scratch.span_hidden(a, width, d - rad)
    }
}

/// The directions an edge may leave `src` in, as (start, width) pseudo-angle
/// spans: for a vertex the two tangent cones (from the previous edge's
/// direction round to the next edge's reversed, and the opposite), else the
/// full turn.
fn cones_of(src: &Point, source: &Source) -> Vec<(f64, f64)> {
    match source {
        Source::Point => vec![(0.0, PERIOD)],
        Source::Vertex { prev, next, .. } => {
            let to_prev = prev - src;
            let to_next = next - src;
            let a = pseudo(to_prev.x, to_prev.y);
            let b = pseudo(-to_next.x, -to_next.y);
            let c = pseudo(-to_prev.x, -to_prev.y);
            let d = pseudo(to_next.x, to_next.y);
            vec![(a, wrap(b - a)), (c, wrap(d - c))]
        }
    }
}

/// The pseudo-angle span and distances of a convex polygon seen from `src`
/// (outside it); `None` when src is on it or too close to judge.
fn sector_of(src: &Point, poly: &[Point]) -> Option<Sector> {
    let d0 = poly[0] - src;
    let a0 = pseudo(d0.x, d0.y);
    let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
    let (mut min_dist, mut max_dist) = (f64::INFINITY, 0.0_f64);
    for p in poly {
        let d = p - src;
        let n2 = d.norm_squared();
        if n2 < 1e-18 {
            return None;
        }
        let n = n2.sqrt();
        min_dist = min_dist.min(n);
        max_dist = max_dist.max(n);
        let mut rel = wrap(pseudo(d.x, d.y) - a0);
        if rel > 2.0 {
            rel -= PERIOD;
        }
        lo = lo.min(rel);
        hi = hi.max(rel);
    }
    let width = hi - lo;
    (width > 2.0 * ANGLE_EPS && width < 2.0 - 1e-6).then_some(Sector {
        start: wrap(a0 + lo),
        width,
        min_dist,
        max_dist,
    })
}

/// A first search square about the typical spacing of polygons.
fn initial_radius(space: &Space) -> f64 {
    let area = ((space.hi.x - space.lo.x) * (space.hi.y - space.lo.y))
        .abs()
        .max(1e-6);
    let n = space.len().max(1) as f64;
    (area / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(cx: f64, cy: f64, h: f64) -> Vec<Point> {
        vec![
            Point::new(cx - h, cy - h),
            Point::new(cx + h, cy - h),
            Point::new(cx + h, cy + h),
            Point::new(cx - h, cy + h),
        ]
    }

    #[test]
    fn touching_is_allowed_crossing_is_not() {
        let sq = square(0.0, 0.0, 1.0);
        assert!(!crosses_interior(
            &Point::new(-2.0, 1.0),
            &Point::new(2.0, 1.0),
            &sq
        ));
        assert!(!crosses_interior(
            &Point::new(-1.0, -1.0),
            &Point::new(1.0, 1.0 + 1e-3),
            &[sq[0], sq[1], sq[2]]
        ));
        assert!(crosses_interior(
            &Point::new(-2.0, 0.5),
            &Point::new(2.0, 0.5),
            &sq
        ));
        assert!(crosses_interior(
            &Point::new(-1.0, -1.0),
            &Point::new(1.0, 1.0),
            &sq
        ));
        assert!(!crosses_interior(
            &Point::new(2.0, 2.0),
            &Point::new(3.0, 3.0),
            &sq
        ));
    }

    #[test]
    fn pseudo_angles_are_monotonic_and_antipodal() {
        let mut last = -1.0;
        for k in 0..360 {
            let a = (k as f64).to_radians();
            let p = pseudo(a.cos(), a.sin());
            assert!(p > last && (0.0..4.0).contains(&p));
            last = p;
            let q = pseudo(-a.cos(), -a.sin());
            assert!((wrap(q - p) - 2.0).abs() < 1e-9);
        }
    }

    #[test]
    fn graph_of_two_squares() {
        let space = Space::new(
            &[square(2.0, 2.0, 0.5), square(4.0, 2.0, 0.5)],
            Point::new(0.0, 0.0),
            Point::new(6.0, 4.0),
        );
        let g = VisGraph::build(space);
        assert_eq!(g.node_count(), 8);
        // Each square: 4 sides; between them: 2 outer bitangents + 2 crossing ones
        // collapse to... the inner crossing tangents pass through the gap.
        assert!(g.edge_count() >= 8 + 4);
        let from = g.visible_from_point(&Point::new(0.5, 2.0));
        assert_eq!(
            from.len(),
            2,
            "only the two left corners of the first square are tangent and visible"
        );
    }
}
