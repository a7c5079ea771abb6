//! Coastal navigation (Roy, Burgard, Fox and Thrun, 1999, for Minerva in a
//! museum): a robot that localizes on short-range sensors should not take
//! the shortest way across an open room, where its ring sees nothing and its
//! pose is dead reckoning, when a way along the walls and cases it can see
//! costs little more.
//!
//! A path's coastal cost is its length plus `weight` times its *blind*
//! length: the part farther than `reach_m` from every surface the range
//! sensors see (the walls and the cases that are not glass; the caller
//! says which). [`Coastal::better_path`] plans on a grid over the same
//! configuration space as the visibility graph (A* with that cost, moves
//! checked with [`Space::segment_clear`]), pulls the grid path tight where
//! that makes it no blinder, and keeps whichever of it and the shortest path
//! costs less. So with `weight` 0 nothing changes, and the result is never
//! worse than the shortest path by the coastal cost, nor ever through an
//! obstacle.

use std::collections::BinaryHeap;

use guia_map::geom::{self, Point};

use crate::search::Open;
use crate::visgraph::Space;

/// Slack (metres of blind travel) a pulled segment may add over the grid
/// moves it replaces: about one grid move's worth.
const PULL_SLACK_M: f64 = 0.05;

/// The distance from each cell of a grid to the nearest surface the range
/// sensors see.
#[derive(Debug, Clone)]
pub struct Landmarks {
    lo: Point,
    cell_m: f64,
    nx: usize,
    ny: usize,
    dist: Vec<f32>,
}

impl Landmarks {
    /// The field over `[lo, hi]` at `cell_m`, from the seen surfaces: closed
    /// polygons (obstacles whose boundary echoes) and the inner rectangle of
    /// the wall band (`walls`, its low and high corners), if any.
    pub fn new(
        surfaces: &[Vec<Point>],
        walls: Option<(Point, Point)>,
        lo: Point,
        hi: Point,
        cell_m: f64,
    ) -> Result<Self, String> {
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(format!("landmark cell_m = {cell_m} must be > 0"));
        }
        let (w, h) = (hi.x - lo.x, hi.y - lo.y);
        if !(w.is_finite() && h.is_finite() && w > 0.0 && h > 0.0) {
            return Err(format!(
                "landmark bounds ({:.3}, {:.3})-({:.3}, {:.3}) are empty",
                lo.x, lo.y, hi.x, hi.y
            ));
        }
        let nx = (w / cell_m).ceil() as usize + 1;
        let ny = (h / cell_m).ceil() as usize + 1;
        if nx.saturating_mul(ny) > 4_000_000 {
            return Err(format!(
                "landmark grid of {nx} x {ny} cells is too large; raise cell_m = {cell_m}"
            ));
        }
        let mut segments: Vec<(Point, Point)> = Vec::new();
        for poly in surfaces.iter().filter(|p| p.len() >= 2) {
            for i in 0..poly.len() {
                segments.push((poly[i], poly[(i + 1) % poly.len()]));
            }
        }
        let mut dist = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let p = Point::new(lo.x + i as f64 * cell_m, lo.y + j as f64 * cell_m);
                let mut d = walls.map_or(f64::INFINITY, |(a, b)| {
                    (p.x - a.x)
                        .min(b.x - p.x)
                        .min(p.y - a.y)
                        .min(b.y - p.y)
                        .max(0.0)
                });
                for (a, b) in &segments {
                    d = d.min(geom::dist_point_segment(&p, a, b));
                }
                dist.push(d as f32);
            }
        }
        Ok(Landmarks {
            lo,
            cell_m,
            nx,
            ny,
            dist,
        })
    }

    /// The distance from p to the nearest seen surface (the nearest cell's;
    /// infinite off the grid).
    pub fn distance(&self, p: &Point) -> f64 {
        let i = ((p.x - self.lo.x) / self.cell_m).round();
        let j = ((p.y - self.lo.y) / self.cell_m).round();
        if !(i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny) {
            return f64::INFINITY;
        }
        f64::from(self.dist[j as usize * self.nx + i as usize])
    }
}

/// The coastal cost and the grid it plans on.
#[derive(Debug, Clone)]
pub struct Coastal {
    pub landmarks: Landmarks,
    /// Seen within this distance of the robot's centre (metres).
    pub reach_m: f64,
    /// Extra cost of a metre driven blind, in metres of path.
    pub weight: f64,
    /// The planning grid's cell (metres).
    pub grid_m: f64,
}

/// 8-connected moves.
const MOVES: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

impl Coastal {
    /// Checks the numbers; the reason names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.reach_m) {
            return Err(format!("coastal reach_m = {} must be > 0", self.reach_m));
        }
        if !(self.weight.is_finite() && self.weight >= 0.0) {
            return Err(format!("coastal weight = {} must be >= 0", self.weight));
        }
        if !pos(self.grid_m) {
            return Err(format!("coastal grid_m = {} must be > 0", self.grid_m));
        }
        Ok(())
    }

    /// The length of segment ab farther than `reach_m` from every seen surface.
    pub fn blind_m(&self, a: &Point, b: &Point) -> f64 {
        let len = (b - a).norm();
        let step = self.landmarks.cell_m.min(self.grid_m) / 2.0;
        let n = (len / step).ceil().max(1.0) as usize;
        let blind = (0..n)
            .filter(|&k| {
                let t = (k as f64 + 0.5) / n as f64;
                self.landmarks.distance(&(a + (b - a) * t)) > self.reach_m
            })
            .count();
        len * blind as f64 / n as f64
    }

    /// Length plus `weight` times the blind length of a polyline.
    pub fn cost(&self, path: &[Point]) -> f64 {
        path.windows(2)
            .map(|w| (w[1] - w[0]).norm() + self.weight * self.blind_m(&w[0], &w[1]))
            .sum()
    }

    /// The blind length of a polyline.
    pub fn path_blind_m(&self, path: &[Point]) -> f64 {
        path.windows(2).map(|w| self.blind_m(&w[0], &w[1])).sum()
    }

    /// Of the shortest path (free in `space`) and a coastal one from its
    /// first point to its last, the one of least coastal cost.
    pub fn better_path(&self, space: &Space, shortest: Vec<Point>) -> Vec<Point> {
        if self.weight <= 0.0 || shortest.len() < 2 || self.path_blind_m(&shortest) <= 0.0 {
            return shortest;
        }
        let (start, goal) = (shortest[0], shortest[shortest.len() - 1]);
        match self.grid_path(space, &start, &goal) {
            Some(coastal) if self.cost(&coastal) < self.cost(&shortest) => coastal,
            _ => shortest,
        }
    }

    /// A* on the grid over `space` from start to goal with the coastal cost,
    /// then pulled tight; `None` when the grid finds no way.
    fn grid_path(&self, space: &Space, start: &Point, goal: &Point) -> Option<Vec<Point>> {
        let g = self.grid_m;
        let nx = ((space.hi.x - space.lo.x) / g).floor() as i64 + 1;
        let ny = ((space.hi.y - space.lo.y) / g).floor() as i64 + 1;
        if nx <= 0 || ny <= 0 || nx.saturating_mul(ny) > 4_000_000 {
            return None;
        }
        let centre = |c: usize| -> Point {
            let (i, j) = (c as i64 % nx, c as i64 / nx);
            Point::new(space.lo.x + i as f64 * g, space.lo.y + j as f64 * g)
        };
        let cells = (nx * ny) as usize;
        let free: Vec<bool> = (0..cells)
            .map(|c| space.containing(&centre(c), None).is_none())
            .collect();
        let blind: Vec<bool> = (0..cells)
            .map(|c| self.landmarks.distance(&centre(c)) > self.reach_m)
            .collect();
        let step_cost = |a: &Point, b: &Point| (b - a).norm() + self.weight * self.blind_m(a, b);
        // Start and goal join the cells about them that they see.
        let near = |p: &Point| -> Vec<usize> {
            let (ci, cj) = (
                ((p.x - space.lo.x) / g).round() as i64,
                ((p.y - space.lo.y) / g).round() as i64,
            );
            let mut out = Vec::new();
            for dj in -2..=2 {
                for di in -2..=2 {
                    let (i, j) = (ci + di, cj + dj);
                    if i < 0 || j < 0 || i >= nx || j >= ny {
                        continue;
                    }
                    let c = (j * nx + i) as usize;
                    if free[c] && space.segment_clear(p, &centre(c)) {
                        out.push(c);
                    }
                }
            }
            out
        };
        let from_start = near(start);
        let to_goal: Vec<(usize, f64)> = near(goal)
            .into_iter()
            .map(|c| (c, step_cost(&centre(c), goal)))
            .collect();
        if from_start.is_empty() || to_goal.is_empty() {
            return None;
        }
        let goal_node = cells;
        let mut goal_cost = vec![f64::NAN; cells];
        for &(c, cost) in &to_goal {
            goal_cost[c] = cost;
        }
        let mut best = vec![f64::INFINITY; cells + 1];
        let mut parent = vec![usize::MAX; cells + 1];
        let mut heap = BinaryHeap::new();
        for &c in &from_start {
            let cost = step_cost(start, &centre(c));
            if cost < best[c] {
                best[c] = cost;
                heap.push(Open {
                    f: cost + (goal - centre(c)).norm(),
                    g: cost,
                    node: c,
                });
            }
        }
        while let Some(Open {
            g: at_cost,
            node: cell,
            ..
        }) = heap.pop()
        {
            if at_cost > best[cell] {
                continue;
            }
            if cell == goal_node {
                break;
            }
            let here = centre(cell);
            if !goal_cost[cell].is_nan() {
                let cand = at_cost + goal_cost[cell];
                if cand < best[goal_node] {
                    best[goal_node] = cand;
                    parent[goal_node] = cell;
                    heap.push(Open {
                        f: cand,
                        g: cand,
                        node: goal_node,
                    });
                }
            }
            let (i, j) = (cell as i64 % nx, cell as i64 / nx);
            for (di, dj) in MOVES {
                let (a, b) = (i + di, j + dj);
                if a < 0 || b < 0 || a >= nx || b >= ny {
                    continue;
                }
                let next = (b * nx + a) as usize;
                if !free[next] {
                    continue;
                }
                let there = centre(next);
                let len = (there - here).norm();
                let blind_part = f64::from(u8::from(blind[cell]) + u8::from(blind[next])) / 2.0;
                let cand = at_cost + len * (1.0 + self.weight * blind_part);
                if cand < best[next] && space.segment_clear(&here, &there) {
                    best[next] = cand;
                    parent[next] = cell;
                    heap.push(Open {
                        f: cand + (goal - there).norm(),
                        g: cand,
                        node: next,
                    });
                }
            }
        }
        if parent[goal_node] == usize::MAX {
            return None;
        }
        let mut cells_back = Vec::new();
        let mut at = parent[goal_node];
        while at != usize::MAX {
            cells_back.push(at);
            at = parent[at];
        }
        let raw: Vec<Point> = std::iter::once(*start)
            .chain(cells_back.iter().rev().map(|&c| centre(c)))
            .chain(std::iter::once(*goal))
            .collect();
        Some(self.pull(space, &raw))
    }

    /// Drops grid points while the straight segment that replaces them is
    /// clear and no blinder than the moves it replaces (plus a grid move's
    /// slack): the grid's staircase becomes straight runs and bends.
    fn pull(&self, space: &Space, raw: &[Point]) -> Vec<Point> {
        let mut along = vec![0.0; raw.len()];
        for k in 1..raw.len() {
            along[k] = along[k - 1] + self.blind_m(&raw[k - 1], &raw[k]);
        }
        let mut out = vec![raw[0]];
        let mut i = 0;
        while i + 1 < raw.len() {
            let mut j = i + 1;
            while j + 1 < raw.len()
                && space.segment_clear(&raw[i], &raw[j + 1])
                && self.blind_m(&raw[i], &raw[j + 1]) <= along[j + 1] - along[i] + PULL_SLACK_M
            {
                j += 1;
            }
            out.push(raw[j]);
            i = j;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> (Space, Coastal) {
        // A 12 m x 8 m room, walls seen, nothing inside it.
        let (lo, hi) = (Point::new(0.0, 0.0), Point::new(12.0, 8.0));
        let space = Space::new(&[], Point::new(0.5, 0.5), Point::new(11.5, 7.5));
        let landmarks = Landmarks::new(&[], Some((lo, hi)), lo, hi, 0.1).unwrap();
        let coastal = Coastal {
            landmarks,
            reach_m: 1.5,
            weight: 2.0,
            grid_m: 0.25,
        };
        (space, coastal)
    }

    #[test]
    fn the_field_is_the_distance_to_the_nearest_seen_surface() {
        let (lo, hi) = (Point::new(0.0, 0.0), Point::new(10.0, 10.0));
        let case = vec![
            Point::new(4.0, 4.0),
            Point::new(6.0, 4.0),
            Point::new(6.0, 6.0),
            Point::new(4.0, 6.0),
        ];
        let f = Landmarks::new(&[case], Some((lo, hi)), lo, hi, 0.1).unwrap();
        assert!((f.distance(&Point::new(5.0, 3.0)) - 1.0).abs() < 1e-6);
        assert!((f.distance(&Point::new(1.0, 5.0)) - 1.0).abs() < 1e-6);
        assert!((f.distance(&Point::new(2.0, 2.0)) - 2.0).abs() < 1e-6);
        assert_eq!(f.distance(&Point::new(-5.0, 5.0)), f64::INFINITY);
        assert!(Landmarks::new(&[], None, lo, hi, 0.0).is_err());
        assert!(Landmarks::new(&[], None, hi, lo, 0.1).is_err());
    }

    #[test]
    fn a_crossing_of_an_open_room_goes_along_its_walls() {
        let (space, coastal) = room();
        let (a, b) = (Point::new(1.0, 4.0), Point::new(11.0, 4.0));
        let straight = vec![a, b];
        // The straight crossing is blind from 1.5 m to 10.5 m.
        assert!((coastal.path_blind_m(&straight) - 9.0).abs() < 0.1);
        let path = coastal.better_path(&space, straight.clone());
        assert!(path.len() > 2, "{path:?}");
        assert!(coastal.path_blind_m(&path) < 3.0, "{path:?}");
        assert!(coastal.cost(&path) < coastal.cost(&straight));
        assert!(path.windows(2).all(|w| space.segment_clear(&w[0], &w[1])));
        assert_eq!((path[0], path[path.len() - 1]), (a, b));
    }

    #[test]
    fn weight_zero_or_a_seen_way_keeps_the_shortest_path() {
        let (space, mut coastal) = room();
        let along_wall = vec![Point::new(1.0, 1.0), Point::new(11.0, 1.0)];
        assert_eq!(coastal.better_path(&space, along_wall.clone()), along_wall);
        coastal.weight = 0.0;
        let across = vec![Point::new(1.0, 4.0), Point::new(11.0, 4.0)];
        assert_eq!(coastal.better_path(&space, across.clone()), across);
    }

    #[test]
    fn the_coastal_path_never_crosses_an_obstacle() {
        let (_, coastal) = room();
        // A long case across the middle, one gap at the top.
        let wall = geom::to_ccw(&[
            Point::new(5.8, 0.5),
            Point::new(6.2, 0.5),
            Point::new(6.2, 6.0),
            Point::new(5.8, 6.0),
        ]);
        let space = Space::new(&[wall], Point::new(0.5, 0.5), Point::new(11.5, 7.5));
        let shortest = vec![
            Point::new(1.0, 3.0),
            Point::new(5.8, 6.0),
            Point::new(6.2, 6.0),
            Point::new(11.0, 3.0),
        ];
        let path = coastal.better_path(&space, shortest.clone());
        assert!(
            path.windows(2).all(|w| space.segment_clear(&w[0], &w[1])),
            "{path:?}"
        );
        assert!(coastal.cost(&path) <= coastal.cost(&shortest));
    }
}
