//! The robot-centred local grid (the seed's "enrejado", 4.3.5.3): the map's
//! static obstacles around the robot and the sensed ones, inflated by the
//! robot radius plus the local safety distance, 8-connected.
//!
//! Built from scratch every cycle: an exact-ish Euclidean distance
//! transform (nearest-source propagation in two raster passes) gives every
//! cell its distance to the nearest obstacle cell and that obstacle's kind,
//! so inflation, the viewer's cell values and the clearance that limits the
//! speed all come from one pass.

use crate::geometry::Point;
use crate::search::Passable;

/// Cell values as in `map.v1.CellValue` (the seed's LIBRE, OBSTACULO, ...).
pub mod cell {
    pub const FREE: u8 = 1;
    pub const OBSTACLE: u8 = 2;
    pub const SAFETY: u8 = 3;
    pub const LOCAL_OBSTACLE: u8 = 4;
    pub const LOCAL_SAFETY: u8 = 5;
}

/// A sensed obstacle: a disc in the map frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disc {
    pub center: Point,
    pub radius_m: f64,
    pub id: u64,
}

/// A window of the map service's occupancy grid (`map.v1.Grid`), with the
/// map's extent: everything outside `[0, width] x [0, height]` is a wall.
#[derive(Clone, Debug, PartialEq)]
pub struct StaticWindow {
    pub origin: Point,
    pub cell_m: f64,
    pub width: usize,
    pub height: usize,
    /// One `cell::*` value per cell, row 0 lowest y.
    pub cells: Vec<u8>,
    pub map_width_m: f64,
    pub map_height_m: f64,
}

impl StaticWindow {
    /// True when `p` is a static obstacle: an OBSTACLE cell of the window or
    /// outside the map. Unknown (inside the map, outside the window) is free.
    fn is_obstacle(&self, p: Point) -> bool {
        if p.x < 0.0 || p.y < 0.0 || p.x >= self.map_width_m || p.y >= self.map_height_m {
            return true;
        }
        let col = ((p.x - self.origin.x) / self.cell_m).floor();
        let row = ((p.y - self.origin.y) / self.cell_m).floor();
        if col < 0.0 || row < 0.0 || col >= self.width as f64 || row >= self.height as f64 {
            return false;
        }
        self.cells[row as usize * self.width + col as usize] == cell::OBSTACLE
    }
}

const NONE: u32 = u32::MAX;

/// The local grid around the robot.
#[derive(Clone, Debug)]
pub struct LocalGrid {
    origin: Point,
    cell_m: f64,
    size: usize,
    inflation_m: f64,
    /// Nearest obstacle cell (index) of each cell, or NONE.
    nearest: Vec<u32>,
    /// Distance to it in metres (infinite when none).
    distance_m: Vec<f32>,
    /// 0 free-space cell, 1 static obstacle cell, 2 sensed obstacle cell.
    source: Vec<u8>,
}

impl LocalGrid {
    /// A `2 * half_size_m` square grid of `cell_m` cells centred on `center`.
    /// `inflation_m` (robot radius + local safety) marks cells the robot's
    /// centre may not enter.
    pub fn build(
        center: Point,
        half_size_m: f64,
        cell_m: f64,
        inflation_m: f64,
        static_map: Option<&StaticWindow>,
        discs: &[Disc],
    ) -> Self {
        let size = ((2.0 * half_size_m / cell_m).ceil() as usize).max(1);
        // Cells on a fixed lattice of the map frame: as the robot moves the
        // obstacles fall in the same cells, so the grid does not flicker.
        let snap = |v: f64| (v / cell_m).floor() * cell_m;
        let origin = Point::new(snap(center.x - half_size_m), snap(center.y - half_size_m));
        let n = size * size;
        let mut grid = Self {
            origin,
            cell_m,
            size,
            inflation_m,
            nearest: vec![NONE; n],
            distance_m: vec![f32::INFINITY; n],
            source: vec![0; n],
        };
        if let Some(window) = static_map {
            for row in 0..size {
                for col in 0..size {
                    if window.is_obstacle(grid.cell_center(col, row)) {
                        grid.source[row * size + col] = 1;
                    }
                }
            }
        }
        for disc in discs {
            grid.stamp_disc(disc);
        }
        grid.distance_transform();
        grid
    }

    fn stamp_disc(&mut self, disc: &Disc) {
        let r = disc.radius_m.max(0.0);
        let lo_c = ((disc.center.x - r - self.origin.x) / self.cell_m)
            .floor()
            .max(0.0) as usize;
        let lo_r = ((disc.center.y - r - self.origin.y) / self.cell_m)
            .floor()
            .max(0.0) as usize;
        let hi_c = ((disc.center.x + r - self.origin.x) / self.cell_m).floor();
        let hi_r = ((disc.center.y + r - self.origin.y) / self.cell_m).floor();
        if hi_c < 0.0 || hi_r < 0.0 {
            return;
        }
        let hi_c = (hi_c as usize).min(self.size - 1);
        let hi_r = (hi_r as usize).min(self.size - 1);
        let mut any = false;
        for row in lo_r..=hi_r {
            for col in lo_c..=hi_c {
                if self.cell_center(col, row).distance(disc.center) <= r {
                    self.source[row * self.size + col] = 2;
                    any = true;
                }
            }
        }
        // A disc smaller than a cell still occupies the cell of its centre.
        if !any {
            if let Some((col, row)) = self.cell_of(disc.center) {
                self.source[row * self.size + col] = 2;
            }
        }
    }

    fn distance_transform(&mut self) {
        let size = self.size;
        for i in 0..size * size {
            if self.source[i] != 0 {
                self.nearest[i] = i as u32;
                self.distance_m[i] = 0.0;
            }
        }
        let forward = [(-1i64, 0i64), (-1, -1), (0, -1), (1, -1)];
        let backward = [(1i64, 0i64), (1, 1), (0, 1), (-1, 1)];
        for row in 0..size {
            for col in 0..size {
                self.relax(col, row, &forward);
            }
            for col in (0..size).rev() {
                self.relax(col, row, &[(1, 0)]);
            }
        }
        for row in (0..size).rev() {
            for col in (0..size).rev() {
                self.relax(col, row, &backward);
            }
            for col in 0..size {
                self.relax(col, row, &[(-1, 0)]);
            }
        }
    }

    #[inline]
    fn relax(&mut self, col: usize, row: usize, offsets: &[(i64, i64)]) {
        let size = self.size as i64;
        let i = row * self.size + col;
        for &(dc, dr) in offsets {
            let (nc, nr) = (col as i64 + dc, row as i64 + dr);
            if nc < 0 || nr < 0 || nc >= size || nr >= size {
                continue;
            }
            let src = self.nearest[(nr * size + nc) as usize];
            if src == NONE || src == self.nearest[i] {
                continue;
            }
            let (sc, sr) = (src as usize % self.size, src as usize / self.size);
            let d = ((sc as f64 - col as f64).hypot(sr as f64 - row as f64) * self.cell_m) as f32;
            if d < self.distance_m[i] {
                self.distance_m[i] = d;
                self.nearest[i] = src;
            }
        }
    }

    pub fn size(&self) -> usize {
        self.size
    }
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }
    pub fn origin(&self) -> Point {
        self.origin
    }
    pub fn inflation_m(&self) -> f64 {
        self.inflation_m
    }

    /// Centre of cell `(col, row)` in the map frame.
    pub fn cell_center(&self, col: usize, row: usize) -> Point {
        Point::new(
            self.origin.x + (col as f64 + 0.5) * self.cell_m,
            self.origin.y + (row as f64 + 0.5) * self.cell_m,
        )
    }

    /// The cell holding `p`, or None outside the grid.
    pub fn cell_of(&self, p: Point) -> Option<(usize, usize)> {
        let col = ((p.x - self.origin.x) / self.cell_m).floor();
        let row = ((p.y - self.origin.y) / self.cell_m).floor();
        let inside = col >= 0.0 && row >= 0.0 && col < self.size as f64 && row < self.size as f64;
        inside.then_some((col as usize, row as usize))
    }

    /// Distance from `p` to the nearest obstacle in the grid (infinite when
    /// none or when `p` is outside the grid).
    pub fn obstacle_distance(&self, p: Point) -> f64 {
        self.cell_of(p).map_or(f64::INFINITY, |(c, r)| {
            self.distance_m[r * self.size + c] as f64
        })
    }

    /// True when the robot's centre may not be at `p`. Outside the grid is
    /// beyond the search radius, where only the global planner knows: free.
    pub fn is_blocked(&self, p: Point) -> bool {
        self.obstacle_distance(p) < self.inflation_m
    }

    /// The first blocked point on the segment `a -> b` (sampled every half
    /// cell), or None when it is all free.
    pub fn first_blocked(&self, a: Point, b: Point) -> Option<Point> {
        let steps = (a.distance(b) / (self.cell_m * 0.5)).ceil().max(1.0) as usize;
        (0..=steps)
            .map(|k| a.lerp(b, k as f64 / steps as f64))
            .find(|&p| self.is_blocked(p))
    }

    /// The nearest free cell to `cell` within `max_cells` (rings outwards),
    /// for a robot standing in an inflated band.
    pub fn nearest_free(&self, cell: (usize, usize), max_cells: usize) -> Option<(usize, usize)> {
        let mut best: Option<((usize, usize), i64)> = None;
        let (c0, r0) = (cell.0 as i64, cell.1 as i64);
        let m = max_cells as i64;
        for r in (r0 - m).max(0)..=(r0 + m).min(self.size as i64 - 1) {
            for c in (c0 - m).max(0)..=(c0 + m).min(self.size as i64 - 1) {
                let d2 = (c - c0).pow(2) + (r - r0).pow(2);
                if self.is_free(c as usize, r as usize) && best.is_none_or(|(_, b)| d2 < b) {
                    best = Some(((c as usize, r as usize), d2));
                }
            }
        }
        best.map(|(c, _)| c)
    }

    /// The cell values (`map.v1.CellValue`) row by row, for the viewer.
    pub fn cell_values(&self) -> Vec<u8> {
        (0..self.size * self.size)
            .map(|i| {
                let local = self.nearest[i] != NONE && self.source[self.nearest[i] as usize] == 2;
                match (
                    self.source[i],
                    (self.distance_m[i] as f64) < self.inflation_m,
                    local,
                ) {
                    (1, _, _) => cell::OBSTACLE,
                    (2, _, _) => cell::LOCAL_OBSTACLE,
                    (_, true, true) => cell::LOCAL_SAFETY,
                    (_, true, false) => cell::SAFETY,
                    _ => cell::FREE,
                }
            })
            .collect()
    }
}

impl Passable for LocalGrid {
    fn width(&self) -> usize {
        self.size
    }
    fn height(&self) -> usize {
        self.size
    }
    #[inline]
    fn is_free(&self, x: usize, y: usize) -> bool {
        (self.distance_m[y * self.size + x] as f64) >= self.inflation_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc(x: f64, y: f64, r: f64) -> Disc {
        Disc {
            center: Point::new(x, y),
            radius_m: r,
            id: 0,
        }
    }

    #[test]
    fn distance_transform_is_close_to_euclidean() {
        let grid = LocalGrid::build(
            Point::new(0.0, 0.0),
            1.0,
            0.02,
            0.3,
            None,
            &[disc(0.3, -0.2, 0.1)],
        );
        for (x, y) in [(-0.8, 0.7), (0.9, 0.9), (0.3, 0.5), (-0.5, -0.9)] {
            let p = Point::new(x, y);
            let exact = (p.distance(Point::new(0.3, -0.2)) - 0.1).max(0.0);
            let d = grid.obstacle_distance(p);
            assert!((d - exact).abs() < 0.03, "at {p:?}: {d} vs {exact}");
        }
    }

    #[test]
    fn inflation_blocks_and_values_name_the_kind() {
        let window = StaticWindow {
            origin: Point::new(0.0, 0.0),
            cell_m: 0.1,
            width: 40,
            height: 40,
            cells: (0..1600)
                .map(|i| {
                    if i % 40 < 5 {
                        cell::OBSTACLE
                    } else {
                        cell::FREE
                    }
                })
                .collect(),
            map_width_m: 4.0,
            map_height_m: 4.0,
        };
        let grid = LocalGrid::build(
            Point::new(2.0, 2.0),
            1.9,
            0.05,
            0.4,
            Some(&window),
            &[disc(3.0, 2.0, 0.2)],
        );
        assert!(
            grid.is_blocked(Point::new(0.6, 2.0)),
            "0.1 m from the static band"
        );
        assert!(!grid.is_blocked(Point::new(1.0, 2.0)), "0.5 m from it");
        assert!(
            grid.is_blocked(Point::new(2.45, 2.0)),
            "0.35 m from the disc edge"
        );
        assert!(
            !grid.is_blocked(Point::new(2.3, 2.0)),
            "0.5 m from the disc edge"
        );
        let values = grid.cell_values();
        let at = |p: Point| grid.cell_of(p).map(|(c, r)| values[r * grid.size() + c]);
        assert_eq!(at(Point::new(0.2, 2.0)), Some(cell::OBSTACLE));
        assert_eq!(at(Point::new(0.6, 2.0)), Some(cell::SAFETY));
        assert_eq!(at(Point::new(3.0, 2.0)), Some(cell::LOCAL_OBSTACLE));
        assert_eq!(at(Point::new(2.45, 2.0)), Some(cell::LOCAL_SAFETY));
        assert_eq!(at(Point::new(1.5, 1.0)), Some(cell::FREE));
        assert!(grid
            .first_blocked(Point::new(1.5, 1.0), Point::new(3.5, 1.0))
            .is_none());
        let hit = grid
            .first_blocked(Point::new(1.5, 2.0), Point::new(3.5, 2.0))
            .unwrap();
        assert!((hit.x - 2.4).abs() < 0.06, "hit at {hit:?}");
    }

    #[test]
    fn tiny_disc_still_occupies_its_cell_and_outside_is_free() {
        let grid = LocalGrid::build(
            Point::new(0.0, 0.0),
            1.0,
            0.1,
            0.2,
            None,
            &[disc(0.51, 0.51, 0.001)],
        );
        assert!(grid.is_blocked(Point::new(0.55, 0.55)));
        assert!(!grid.is_blocked(Point::new(5.0, 5.0)));
        let free = grid
            .nearest_free(grid.cell_of(Point::new(0.55, 0.55)).unwrap(), 5)
            .unwrap();
        assert!(
            grid.cell_center(free.0, free.1)
                .distance(Point::new(0.55, 0.55))
                >= 0.2 - 1e-9
        );
    }
}
