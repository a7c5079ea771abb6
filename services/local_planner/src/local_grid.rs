//! The robot-centred local grid (the seed's "enrejado", 4.3.5.3): the map's
//! static obstacles around the robot and the sensed ones, inflated by the
//! robot radius plus the local safety distance, 8-connected.
//!
//! Every cell holds its distance to the nearest obstacle, so inflation, the
//! viewer's cell values and the clearance that limits the speed come from
//! one array. Static obstacles get an exact Euclidean distance transform
//! (Felzenszwalb & Huttenlocher's lower envelope, linear time), rebuilt when
//! the robot has moved or the map changed; sensed discs, which change every
//! cycle, get exact distances stamped around each one (up to the band plus
//! `reach_m`), on top of the static ones, in a fraction of that time.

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

#[cfg(test)]
impl StaticWindow {
    /// A whole map of `width` x `height` cells of `cell_m` from the origin,
    /// obstacle where `obstacle(col, row)` says (test maps).
    pub(crate) fn whole_map(
        width: usize,
        height: usize,
        cell_m: f64,
        obstacle: impl Fn(usize, usize) -> bool,
    ) -> Self {
        let cells = (0..width * height)
            .map(|i| {
                if obstacle(i % width, i / width) {
                    cell::OBSTACLE
                } else {
                    cell::FREE
                }
            })
            .collect();
        StaticWindow {
            origin: Point::new(0.0, 0.0),
            cell_m,
            width,
            height,
            cells,
            map_width_m: width as f64 * cell_m,
            map_height_m: height as f64 * cell_m,
        }
    }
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

impl StaticWindow {
    /// True when the centre `p` of a local cell of `cell_m` is in the
    /// obstacle the window's cells stand for. The map service marks every
    /// cell its obstacle touches, so a wall grows by up to a whole window
    /// cell (10 cm: a wall on the 10 cm lattice grows by all of it, a 2 m
    /// door shrinks to 1.8 m). The region is taken in by half the difference
    /// of the cells on each side that has free space beyond it (its edge
    /// then runs near the boundary cells' centres, within half a window cell
    /// of the true edge); an obstacle one window cell thin is kept whole.
    fn is_solid(&self, p: Point, cell_m: f64) -> bool {
        if !self.is_obstacle(p) {
            return false;
        }
        let h = 0.5 * (self.cell_m - cell_m);
        if h <= 0.0 {
            return true;
        }
        let thick = |a: Point, b: Point| self.is_obstacle(a) == self.is_obstacle(b);
        thick(Point::new(p.x - h, p.y), Point::new(p.x + h, p.y))
            && thick(Point::new(p.x, p.y - h), Point::new(p.x, p.y + h))
    }
}

/// Stands for "no obstacle" in squared cell distances (finite: no NaN).
const FAR: f64 = 1e20;

/// The local grid around the robot.
#[derive(Clone, Debug)]
pub struct LocalGrid {
    origin: Point,
    cell_m: f64,
    size: usize,
    inflation_m: f64,
    reach_m: f64,
    /// How far the static obstacles' edge may be off the true one (half a
    /// window cell on a side, half its diagonal at a corner: 0.75 of a cell,
    /// see `StaticWindow::is_solid`); 0 without a window.
    static_error_m: f64,
    /// Static obstacle cells (from the map window).
    static_cell: Vec<bool>,
    /// Distance to the nearest static obstacle cell, metres.
    static_m: Vec<f32>,
    /// Distance to the nearest sensed disc (infinite beyond its reach).
    local_m: Vec<f32>,
    /// Cells covered by a sensed disc (or holding its centre).
    local_cell: Vec<bool>,
    /// min(static_m, local_m).
    distance_m: Vec<f32>,
    /// The sensed discs stamped in the grid.
    discs: Vec<Disc>,
}

/// Squared distance transform of one line: `d[p] = min_q (p - q)^2 + f[q]`.
fn edt_line(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = -f64::INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        // z[0] is -inf and every s is finite, so this stops at k = 0 at worst.
        let mut s;
        loop {
            let r = v[k];
            s = ((f[q] + (q * q) as f64) - (f[r] + (r * r) as f64)) / (2 * (q - r)) as f64;
            if s > z[k] {
                break;
            }
            k -= 1;
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let r = v[k];
        *out = (q as f64 - r as f64).powi(2) + f[r];
    }
}

impl LocalGrid {
    /// A `2 * half_size_m` square grid of `cell_m` cells around `center`.
    /// `inflation_m` (robot radius + local safety) marks cells the robot's
    /// centre may not enter; distances to sensed discs are computed up to
    /// `inflation_m + reach_m` (beyond: infinite).
    pub fn build(
        center: Point,
        half_size_m: f64,
        cell_m: f64,
        inflation_m: f64,
        static_map: Option<&StaticWindow>,
        discs: &[Disc],
        reach_m: f64,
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
            reach_m,
            static_error_m: static_map.map_or(0.0, |w| 0.75 * w.cell_m),
            static_cell: vec![false; n],
            static_m: vec![f32::INFINITY; n],
            local_m: vec![f32::INFINITY; n],
            local_cell: vec![false; n],
            distance_m: vec![f32::INFINITY; n],
            discs: Vec::new(),
        };
        if let Some(window) = static_map {
            for row in 0..size {
                for col in 0..size {
                    if window.is_solid(grid.cell_center(col, row), cell_m) {
                        grid.static_cell[row * size + col] = true;
                    }
                }
            }
            grid.static_transform();
        }
        grid.update_local(discs, inflation_m);
        grid
    }

    fn static_transform(&mut self) {
        let size = self.size;
        if !self.static_cell.iter().any(|&c| c) {
            return;
        }
        let mut f = vec![0.0; size];
        let mut d = vec![0.0; size];
        let mut v = vec![0usize; size];
        let mut z = vec![0.0; size + 1];
        let mut columns = vec![0.0; size * size];
        for col in 0..size {
            for (row, value) in f.iter_mut().enumerate() {
                *value = if self.static_cell[row * size + col] {
                    0.0
                } else {
                    FAR
                };
            }
            edt_line(&f, &mut d, &mut v, &mut z);
            for (row, &d2) in d.iter().enumerate() {
                columns[row * size + col] = d2;
            }
        }
        for row in 0..size {
            f.copy_from_slice(&columns[row * size..(row + 1) * size]);
            edt_line(&f, &mut d, &mut v, &mut z);
            let out = &mut self.static_m[row * size..(row + 1) * size];
            for (value, &d2) in out.iter_mut().zip(&d) {
                *value = if d2 >= FAR {
                    f32::INFINITY
                } else {
                    (d2.sqrt() * self.cell_m) as f32
                };
            }
        }
    }

    /// New sensed discs (and band), keeping the static part: what changes
    /// every cycle costs only the cells around each disc.
    pub fn update_local(&mut self, discs: &[Disc], inflation_m: f64) {
        self.inflation_m = inflation_m;
        self.local_m.fill(f32::INFINITY);
        self.local_cell.fill(false);
        for disc in discs {
            self.stamp_disc(disc);
        }
        self.discs = discs.to_vec();
        for i in 0..self.distance_m.len() {
            self.distance_m[i] = self.static_m[i].min(self.local_m[i]);
        }
    }

    fn stamp_disc(&mut self, disc: &Disc) {
        let r = disc.radius_m.max(0.0);
        let reach = r + self.inflation_m + self.reach_m + self.cell_m;
        let to_cell = |v: f64, o: f64| ((v - o) / self.cell_m).floor();
        let lo_c = to_cell(disc.center.x - reach, self.origin.x).max(0.0) as usize;
        let lo_r = to_cell(disc.center.y - reach, self.origin.y).max(0.0) as usize;
        let hi_c = to_cell(disc.center.x + reach, self.origin.x);
        let hi_r = to_cell(disc.center.y + reach, self.origin.y);
        if hi_c < 0.0 || hi_r < 0.0 {
            return;
        }
        let hi_c = (hi_c as usize).min(self.size - 1);
        let hi_r = (hi_r as usize).min(self.size - 1);
        for row in lo_r..=hi_r {
            for col in lo_c..=hi_c {
                let d = self.cell_center(col, row).distance(disc.center) - r;
                let i = row * self.size + col;
                if d <= 0.0 {
                    self.local_cell[i] = true;
                }
                let d = d.max(0.0) as f32;
                if d < self.local_m[i] {
                    self.local_m[i] = d;
                }
            }
        }
        // A disc smaller than a cell still occupies the cell of its centre.
        if let Some((col, row)) = self.cell_of(disc.center) {
            let i = row * self.size + col;
            self.local_cell[i] = true;
            self.local_m[i] = 0.0;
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
    pub fn static_error_m(&self) -> f64 {
        self.static_error_m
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

    /// Distance from `p` to the nearest static (map) obstacle cell; infinite
    /// outside the grid or with no map window.
    pub fn static_distance(&self, p: Point) -> f64 {
        self.cell_of(p).map_or(f64::INFINITY, |(c, r)| {
            self.static_m[r * self.size + c] as f64
        })
    }

    /// The sensed discs in the grid (as given to `update_local`).
    pub fn sensed_discs(&self) -> &[Disc] {
        &self.discs
    }

    /// Distance from `p` to the nearest sensed disc kept in the grid
    /// (infinite beyond the discs' reach or outside the grid).
    pub fn sensed_distance(&self, p: Point) -> f64 {
        self.cell_of(p).map_or(f64::INFINITY, |(c, r)| {
            self.local_m[r * self.size + c] as f64
        })
    }

    /// True when a sensed disc is only the echo of a wall or case the map
    /// already has: seen from the robot at `robot` (rim `robot_radius_m`),
    /// the disc's cone (its near edge at range rho on the axis, half angle
    /// atan(radius / rho), as the low level reports an ultrasonic echo)
    /// holds a static obstacle no farther than rho plus a tolerance (half
    /// the radius, for the bulge of merged echoes, plus two cells). Such a
    /// disc adds nothing but its bulge: on an oblique wall it stands out of
    /// the wall by up to its radius and closes doors and corridors the map
    /// leaves open. Something in front of the wall (a visitor) is nearer
    /// than the wall by more than the tolerance and is kept.
    pub fn explained_by_static(&self, robot: Point, robot_radius_m: f64, disc: &Disc) -> bool {
        let to_center = disc.center.distance(robot);
        if to_center < 1e-9 {
            return false;
        }
        let r = disc.radius_m.max(0.0);
        // At contact range the noise puts a wall's echo at the rim or inside
        // it (a 50 cm gap leaves 5 cm a side): its cone is then taken as 45
        // degrees a side, as far as the tolerance.
        let rho = to_center - robot_radius_m - r;
        let (rho, half) = if rho > 0.0 {
            (rho, r.atan2(rho))
        } else {
            (0.0, std::f64::consts::FRAC_PI_4)
        };
        let axis = (disc.center.y - robot.y).atan2(disc.center.x - robot.x);
        let limit = rho + 0.5 * r + 2.0 * self.cell_m;
        const RAYS: usize = 5;
        (0..RAYS).any(|k| {
            let angle = axis - half + 2.0 * half * k as f64 / (RAYS - 1) as f64;
            let (dy, dx) = angle.sin_cos();
            let mount = Point::new(robot.x + robot_radius_m * dx, robot.y + robot_radius_m * dy);
            // Sphere tracing on the static distance transform.
            let mut t = 0.0;
            while t <= limit {
                let p = Point::new(mount.x + t * dx, mount.y + t * dy);
                let d = self.static_distance(p);
                if !d.is_finite() {
                    return false;
                }
                if d <= self.cell_m {
                    return true;
                }
                t += (d - 0.5 * self.cell_m).max(0.5 * self.cell_m);
            }
            false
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
                let banded = (self.distance_m[i] as f64) < self.inflation_m;
                if self.static_cell[i] {
                    cell::OBSTACLE
                } else if self.local_cell[i] {
                    cell::LOCAL_OBSTACLE
                } else if banded && self.local_m[i] <= self.static_m[i] {
                    cell::LOCAL_SAFETY
                } else if banded {
                    cell::SAFETY
                } else {
                    cell::FREE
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
    fn disc_distances_are_euclidean_within_reach() {
        let grid = LocalGrid::build(
            Point::new(0.0, 0.0),
            1.0,
            0.02,
            0.3,
            None,
            &[disc(0.3, -0.2, 0.1)],
            2.0,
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
        let window = StaticWindow::whole_map(40, 40, 0.1, |col, _| col < 5);
        let grid = LocalGrid::build(
            Point::new(2.0, 2.0),
            1.9,
            0.05,
            0.4,
            Some(&window),
            &[disc(3.0, 2.0, 0.2)],
            0.5,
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
    fn static_transform_is_exact_euclidean() {
        let sources = [(5, 5), (20, 12), (21, 12), (8, 25)];
        let window = StaticWindow::whole_map(30, 30, 0.1, |c, r| sources.contains(&(c, r)));
        let grid = LocalGrid::build(Point::new(1.5, 1.5), 1.5, 0.1, 0.3, Some(&window), &[], 0.5);
        for row in 0..grid.size() {
            for col in 0..grid.size() {
                let exact = sources
                    .iter()
                    .map(|&(c, r)| ((c as f64 - col as f64).hypot(r as f64 - row as f64)) * 0.1)
                    .fold(f64::INFINITY, f64::min);
                let got = grid.obstacle_distance(grid.cell_center(col, row));
                assert!(
                    (got - exact).abs() < 1e-5,
                    "({col}, {row}): {got} vs {exact}"
                );
            }
        }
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
            0.5,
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

#[cfg(test)]
mod echo_tests {
    use super::*;

    /// A 10 m x 10 m map at 2 cm with one case, x 5-7, y 4-5 (maps/museo's
    /// "maquina_diferencial").
    fn case_window() -> StaticWindow {
        let cell_m = 0.02;
        StaticWindow::whole_map(500, 500, cell_m, |col, row| {
            let (x, y) = (col as f64 * cell_m, row as f64 * cell_m);
            (5.0 - cell_m..7.0).contains(&x) && (4.0 - cell_m..5.0).contains(&y)
        })
    }

    /// The echo as the simulator's low level reports it: on the beam axis,
    /// near edge at the range, radius the cone's half width.
    fn echo(robot: Point, bearing: f64, range: f64, half_width_rad: f64) -> Disc {
        let r = (range * half_width_rad.tan()).max(0.05);
        let reach = 0.19 + range + r;
        Disc {
            center: Point::new(
                robot.x + reach * bearing.cos(),
                robot.y + reach * bearing.sin(),
            ),
            radius_m: r,
            id: 1,
        }
    }

    #[test]
    fn an_oblique_echo_of_a_mapped_case_is_explained_a_visitor_is_not() {
        let robot = Point::new(6.0, 3.0);
        let grid = LocalGrid::build(robot, 3.0, 0.02, 0.8, Some(&case_window()), &[], 0.5);
        // The 45 degree sensor: its cone's upper ray (55 degrees) meets the
        // case's lower edge at 1.06 m; the disc on the axis stands out of
        // the case toward the path (y 3).
        let mount_y = 3.0 + 0.19 * 55f64.to_radians().sin();
        let range = (4.0 - mount_y) / 55f64.to_radians().sin();
        let wall_echo = echo(robot, 45f64.to_radians(), range, 0.175);
        assert!(grid.static_distance(wall_echo.center) < wall_echo.radius_m * 1.5);
        assert!(grid.explained_by_static(robot, 0.2, &wall_echo));
        // Straight up, echo at the case's face.
        let face = echo(robot, 90f64.to_radians(), 1.0 - 0.19, 0.175);
        assert!(grid.explained_by_static(robot, 0.2, &face));
        // A visitor 0.4 m in front of the case, straight up.
        let visitor = echo(robot, 90f64.to_radians(), 0.6 - 0.19, 0.175);
        assert!(!grid.explained_by_static(robot, 0.2, &visitor));
        // Toward open floor (east): nothing mapped in the cone.
        let open = echo(robot, 0.0, 1.5, 0.175);
        assert!(!grid.explained_by_static(robot, 0.2, &open));
        // No map window: nothing is explained.
        let bare = LocalGrid::build(robot, 3.0, 0.02, 0.8, None, &[], 0.5);
        assert!(!bare.explained_by_static(robot, 0.2, &wall_echo));
    }

    #[test]
    fn an_echo_at_the_rim_is_the_wall_beside_it_or_a_visitor_in_the_open() {
        // The robot 5 cm under the case (y 4..): noise puts the echo inside the rim.
        let robot = Point::new(6.0, 3.75);
        let grid = LocalGrid::build(robot, 3.0, 0.02, 0.8, Some(&case_window()), &[], 0.5);
        let at_rim = |bearing: f64| Disc {
            center: Point::new(
                robot.x + 0.25 * bearing.cos(),
                robot.y + 0.25 * bearing.sin(),
            ),
            radius_m: 0.1,
            id: 1,
        };
        assert!(grid.explained_by_static(robot, 0.2, &at_rim(90f64.to_radians())));
        // The same echo toward open floor is something touching the robot.
        assert!(!grid.explained_by_static(robot, 0.2, &at_rim(-90f64.to_radians())));
    }

    #[test]
    fn a_door_on_the_window_lattice_keeps_its_width() {
        // maps/museo's vestibule door: walls y 9.9-10.1, x < 4 and x > 6,
        // as the map service marks them at 10 cm (every cell they touch:
        // columns up to x 4.0-4.1 and from x 5.9-6.0, rows y 9.8-10.2).
        let window = StaticWindow::whole_map(100, 200, 0.1, |col, row| {
            (98..102).contains(&row) && (col <= 40 || col >= 59)
        });
        let grid = LocalGrid::build(
            Point::new(5.0, 10.0),
            3.0,
            0.02,
            0.8,
            Some(&window),
            &[],
            0.5,
        );
        // Half a window cell of the 10 cm growth is taken back on each side.
        let mid = grid.static_distance(Point::new(5.0, 10.0));
        assert!((mid - 0.95).abs() < 0.021, "door half width {mid}");
        // 0.8 m from the true corner (6.0, 9.9), as the global planner goes:
        // within the band by less than the window's edge error (at a
        // corner the lattice is off by half the cell's diagonal).
        let p = Point::new(6.0 - 0.8 * 0.6, 9.9 - 0.8 * 0.8);
        let d = grid.static_distance(p);
        assert!(d > 0.8 - grid.static_error_m() && d < 0.8, "{d}");
    }

    #[test]
    fn the_seeds_50_cm_gap_is_open_on_a_window_at_the_local_cell_only() {
        // maps/planta3: the table x 0.8-5.2, y 0.5-1.5, marked as the map
        // service marks it (every cell its closed square touches), the map
        // border 0.5 m below it. With 4 cm of safety (inflation 0.24 m) the
        // robot's centre has y 0.24-0.26 through the gap.
        let planta3 = |cell_cm: usize| {
            let cells = |extent_cm: usize| extent_cm / cell_cm;
            StaticWindow::whole_map(
                cells(600),
                cells(200),
                cell_cm as f64 / 100.0,
                |col, row| {
                    let touches = |i: usize, lo: usize, hi: usize| {
                        (i + 1) * cell_cm >= lo && i * cell_cm <= hi
                    };
                    touches(col, 80, 520) && touches(row, 50, 150)
                },
            )
        };
        // The gap's half width as the grid sees it, along its centre line.
        let half_width = |window: &StaticWindow| {
            let grid = LocalGrid::build(
                Point::new(3.0, 0.25),
                3.0,
                0.02,
                0.24,
                Some(window),
                &[],
                0.5,
            );
            (0..=40)
                .map(|k| grid.static_distance(Point::new(1.0 + 0.1 * k as f64, 0.25)))
                .fold(f64::INFINITY, f64::min)
        };
        // At the local cell it is the true 0.25 m within a cell's half
        // (distances run between cell centres): the 0.24 m inflation fits.
        let fine = half_width(&planta3(2));
        assert!((fine - 0.25).abs() <= 0.0101, "{fine}");
        // A 10 cm window moves the table's edge 6 cm into the gap (to the
        // centre of the cell that touches it, less the half cell the grid
        // takes back): 4 cm short of the inflation, closed to any plan.
        let coarse = half_width(&planta3(10));
        assert!(coarse < 0.24 - 0.03, "{coarse}");
    }
}
