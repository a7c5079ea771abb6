//! The map model: the map's geometry, its occupancy grid and a Euclidean
//! distance field over it, and two ray casts on them: sphere tracing on the
//! field (the filter's) and fixed-step marching on the grid (the baseline).
//!
//! The grid covers the map plus a ring of one occupied cell around it, so the
//! map's border is an obstacle even with no wall band. A cell is occupied
//! when its centre is in the wall band or inside a polygon, or when a
//! polygon's edge crosses it (thin polygons never vanish). The field holds,
//! for each cell, the distance from its centre to the nearest occupied cell's
//! centre less half a cell: about the distance to the obstacle's surface
//! (exact Euclidean distance transform, Felzenszwalb and Huttenlocher's
//! two-pass lower envelope of parabolas).

use crate::LocalizerError;

/// The map as the caller gives it: a `width_m` × `height_m` rectangle (x
/// right, y up, origin at a corner) whose border is a wall band `wall_m`
/// thick (free space is the inner rectangle), plus polygons (exhibit cases,
/// tables; vertex lists in metres, either winding). Obstacles the sensors do
/// not see (glass cases) are left out by the caller.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MapGeometry {
    /// Width of the map (x extent), metres.
    pub width_m: f64,
    /// Height of the map (y extent), metres.
    pub height_m: f64,
    /// Thickness of the wall band inside the border, metres (0 allowed).
    pub wall_m: f64,
    /// Obstacles, each a list of vertices `[x, y]` in metres. An empty list
    /// is ignored; one or two vertices are drawn as a point or a segment.
    pub polygons: Vec<Vec<[f64; 2]>>,
}

impl MapGeometry {
    /// Checks the numbers: a positive finite size, a wall band that leaves
    /// free space, finite vertices.
    pub fn validate(&self) -> Result<(), LocalizerError> {
        let bad = |reason: String| Err(LocalizerError::BadMap(reason));
        if !(self.width_m.is_finite() && self.width_m > 0.0) {
            return bad(format!(
                "width_m must be positive and finite, got {}",
                self.width_m
            ));
        }
        if !(self.height_m.is_finite() && self.height_m > 0.0) {
            return bad(format!(
                "height_m must be positive and finite, got {}",
                self.height_m
            ));
        }
        if !(self.wall_m.is_finite() && self.wall_m >= 0.0) {
            return bad(format!(
                "wall_m must be non-negative and finite, got {}",
                self.wall_m
            ));
        }
        if 2.0 * self.wall_m >= self.width_m.min(self.height_m) {
            return bad(format!(
                "wall_m {} leaves no inner rectangle in {} x {} m",
                self.wall_m, self.width_m, self.height_m
            ));
        }
        for (i, poly) in self.polygons.iter().enumerate() {
            if let Some(v) = poly
                .iter()
                .find(|v| !(v[0].is_finite() && v[1].is_finite()))
            {
                return bad(format!("polygons[{i}] has a non-finite vertex {v:?}"));
            }
        }
        Ok(())
    }
}

/// Even-odd point-in-polygon test (the polygon is closed implicitly).
pub fn point_in_polygon(p: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let mut inside = false;
    let n = poly.len();
    if n < 3 {
        return false;
    }
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// The largest grid the field builds, in cells (about 200 MB of field).
const MAX_CELLS: usize = 40_000_000;

/// Occupancy grid and distance field of one map at one cell size.
#[derive(Debug, Clone)]
pub struct DistanceField {
    cell_m: f64,
    inv_cell: f64,
    /// World coordinates of the grid's lower-left corner (one cell outside
    /// the map).
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    /// Approximate distance to the nearest obstacle surface, metres; 0 on
    /// occupied cells.
    dist: Vec<f32>,
    /// The same in half cells, rounded down, saturated at 255: a compact
    /// copy (a quarter of the memory, so it stays in cache) for ray casts.
    steps: Vec<u8>,
    occupied: Vec<bool>,
    width_m: f64,
    height_m: f64,
}

impl DistanceField {
    /// Rasterizes `map` at `cell_m` and computes its distance field.
    pub fn build(map: &MapGeometry, cell_m: f64) -> Result<Self, LocalizerError> {
        map.validate()?;
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(LocalizerError::BadParam(format!(
                "cell_m must be positive, got {cell_m}"
            )));
        }
        let nx = (map.width_m / cell_m).ceil() as usize + 2;
        let ny = (map.height_m / cell_m).ceil() as usize + 2;
        if nx.saturating_mul(ny) > MAX_CELLS {
            return Err(LocalizerError::BadMap(format!(
                "{} x {} m at cell_m {} is {} x {} cells, more than {}",
                map.width_m, map.height_m, cell_m, nx, ny, MAX_CELLS
            )));
        }
        let origin = [-cell_m, -cell_m];
        let mut occupied = vec![false; nx * ny];
        let (w, h, wall) = (map.width_m, map.height_m, map.wall_m);
        for iy in 0..ny {
            let cy = origin[1] + (iy as f64 + 0.5) * cell_m;
            for ix in 0..nx {
                let cx = origin[0] + (ix as f64 + 0.5) * cell_m;
                let border = ix == 0 || iy == 0 || ix == nx - 1 || iy == ny - 1;
                occupied[iy * nx + ix] =
                    border || cx < wall || cx > w - wall || cy < wall || cy > h - wall;
            }
        }
        let mut field = DistanceField {
            cell_m,
            inv_cell: 1.0 / cell_m,
            origin,
            nx,
            ny,
            dist: Vec::new(),
            steps: Vec::new(),
            occupied,
            width_m: w,
            height_m: h,
        };
        for poly in &map.polygons {
            field.fill_polygon(poly);
        }
        field.compute_distances();
        Ok(field)
    }

    fn cell_of(&self, x: f64, y: f64) -> Option<usize> {
        let fx = (x - self.origin[0]) * self.inv_cell;
        let fy = (y - self.origin[1]) * self.inv_cell;
        // Also false for NaN.
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (ix, iy) = (fx as usize, fy as usize);
        if ix >= self.nx || iy >= self.ny {
            return None;
        }
        Some(iy * self.nx + ix)
    }

    fn fill_polygon(&mut self, poly: &[[f64; 2]]) {
        if poly.is_empty() {
            return;
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for v in poly {
            for k in 0..2 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        let to_index = |v: f64, o: f64, n: usize| -> usize {
            (((v - o) * self.inv_cell).floor().max(0.0) as usize).min(n - 1)
        };
        let (ix0, ix1) = (
            to_index(lo[0], self.origin[0], self.nx),
            to_index(hi[0], self.origin[0], self.nx),
        );
        let (iy0, iy1) = (
            to_index(lo[1], self.origin[1], self.ny),
            to_index(hi[1], self.origin[1], self.ny),
        );
        for iy in iy0..=iy1 {
            let cy = self.origin[1] + (iy as f64 + 0.5) * self.cell_m;
            for ix in ix0..=ix1 {
                let cx = self.origin[0] + (ix as f64 + 0.5) * self.cell_m;
                if point_in_polygon([cx, cy], poly) {
                    self.occupied[iy * self.nx + ix] = true;
                }
            }
        }
        // The edges, sampled at a quarter cell, so thin shapes stay.
        let n = poly.len();
        for i in 0..n {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let steps = (len * self.inv_cell * 4.0).ceil() as usize + 1;
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                let (x, y) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
                if let Some(c) = self.cell_of(x, y) {
                    self.occupied[c] = true;
                }
            }
        }
    }

    fn compute_distances(&mut self) {
        let (nx, ny) = (self.nx, self.ny);
        let inf = 1e20_f64;
        let mut sq: Vec<f64> = self
            .occupied
            .iter()
            .map(|&o| if o { 0.0 } else { inf })
            .collect();
        let n = nx.max(ny);
        let mut buf = EdtBuffers::new(n);
        // Columns, then rows.
        let mut line = vec![0.0; ny];
        for ix in 0..nx {
            for iy in 0..ny {
                line[iy] = sq[iy * nx + ix];
            }
            buf.transform(&line[..ny]);
            for iy in 0..ny {
                sq[iy * nx + ix] = buf.out[iy];
            }
        }
        for iy in 0..ny {
            let row = &mut sq[iy * nx..(iy + 1) * nx];
            buf.transform(row);
            row.copy_from_slice(&buf.out[..nx]);
        }
        let half = 0.5 * self.cell_m;
        self.dist = sq
            .iter()
            .zip(&self.occupied)
            .map(|(&d2, &occ)| {
                if occ {
                    0.0
                } else {
                    (d2.sqrt() * self.cell_m - half).max(0.0) as f32
                }
            })
            .collect();
        self.steps = sq
            .iter()
            .zip(&self.occupied)
            .map(|(&d2, &occ)| {
                if occ {
                    0
                } else {
                    (2.0 * d2.sqrt() - 1.0).floor().clamp(1.0, 255.0) as u8
                }
            })
            .collect();
    }

    /// Cell size, metres.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Map width and height, metres.
    pub fn size_m(&self) -> (f64, f64) {
        (self.width_m, self.height_m)
    }

    /// Approximate distance from (x, y) to the nearest obstacle surface,
    /// metres (to within about half a cell); 0 inside obstacles and outside
    /// the map.
    #[inline]
    pub fn distance(&self, x: f64, y: f64) -> f64 {
        match self.cell_of(x, y) {
            Some(c) => self.dist[c] as f64,
            None => 0.0,
        }
    }

    /// True when (x, y) is in an occupied cell or outside the map.
    #[inline]
    pub fn is_occupied(&self, x: f64, y: f64) -> bool {
        match self.cell_of(x, y) {
            Some(c) => self.occupied[c],
            None => true,
        }
    }

    /// Range from (ox, oy) along the unit direction (dx, dy) to the first
    /// obstacle, clamped to `max_m`, by sphere tracing: each step advances by
    /// the field's distance (less half a cell, for the grid's quantization),
    /// and by at least half a cell, until an occupied cell. A start inside an
    /// obstacle gives 0.
    #[inline]
    pub fn sphere_trace(&self, ox: f64, oy: f64, dx: f64, dy: f64, max_m: f64) -> f64 {
        // In grid units (cells); `steps` holds the distance in half cells,
        // at least 1 on free cells and 0 on occupied ones.
        let gx = (ox - self.origin[0]) * self.inv_cell;
        let gy = (oy - self.origin[1]) * self.inv_cell;
        let max = max_m * self.inv_cell;
        let (fnx, fny) = (self.nx as f64, self.ny as f64);
        let mut t = 0.0;
        loop {
            let (fx, fy) = (gx + t * dx, gy + t * dy);
            // Outside the grid (or NaN): as good as a wall.
            if !(fx >= 0.0 && fy >= 0.0 && fx < fnx && fy < fny) {
                return (t * self.cell_m).min(max_m);
            }
            let q = self
                .steps
                .get(fy as usize * self.nx + fx as usize)
                .copied()
                .unwrap_or(0);
            if q == 0 {
                return ((t - 0.25) * self.cell_m).clamp(0.0, max_m);
            }
            // The distance less half a cell for the grid's quantization, and
            // at least half a cell.
            t += 0.5 * (q.max(2) - 1) as f64;
            if t >= max {
                return max_m;
            }
        }
    }

    /// [`DistanceField::sphere_trace`] of several rays at once, interleaved
    /// step by step so that their memory loads overlap (one ray's steps
    /// depend on each other, different rays' do not). `rays[k]` is
    /// `[ox, oy, dx, dy, max_m, t0_m]`, traced from `t0_m` along the ray
    /// (a start the caller knows to be free, or 0); the range goes to
    /// `out[k]`.
    pub fn sphere_trace_batch(&self, rays: &[[f64; 6]], out: &mut [f64]) {
        const LANES: usize = 32;
        let (fnx, fny) = (self.nx as f64, self.ny as f64);
        for (chunk, out) in rays.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let n = chunk.len().min(out.len());
            let mut gx = [0.0; LANES];
            let mut gy = [0.0; LANES];
            let mut max = [0.0; LANES];
            let mut t = [0.0; LANES];
            let mut done = [false; LANES];
            for k in 0..n {
                let r = &chunk[k];
                gx[k] = (r[0] - self.origin[0]) * self.inv_cell;
                gy[k] = (r[1] - self.origin[1]) * self.inv_cell;
                max[k] = r[4] * self.inv_cell;
                t[k] = r[5] * self.inv_cell;
            }
            let mut remaining = n;
            while remaining > 0 {
                for k in 0..n {
                    if done[k] {
                        continue;
                    }
                    let (dx, dy) = (chunk[k][2], chunk[k][3]);
                    let (fx, fy) = (gx[k] + t[k] * dx, gy[k] + t[k] * dy);
                    let finished = if !(fx >= 0.0 && fy >= 0.0 && fx < fnx && fy < fny) {
                        Some(t[k].min(max[k]))
                    } else {
                        let q = self
                            .steps
                            .get(fy as usize * self.nx + fx as usize)
                            .copied()
                            .unwrap_or(0);
                        if q == 0 {
                            Some((t[k] - 0.25).clamp(0.0, max[k]))
                        } else {
                            t[k] += 0.5 * (q.max(2) - 1) as f64;
                            (t[k] >= max[k]).then_some(max[k])
                        }
                    };
                    if let Some(r) = finished {
                        out[k] = r * self.cell_m;
                        done[k] = true;
                        remaining -= 1;
                    }
                }
            }
        }
    }

    /// How far a ray from (x, y) may safely advance in any direction before
    /// it needs another look (the sphere trace's first step), metres; `None`
    /// when (x, y) is in an obstacle or off the map.
    #[inline]
    pub fn free_step(&self, x: f64, y: f64) -> Option<f64> {
        let c = self.cell_of(x, y)?;
        let q = self.steps.get(c).copied().unwrap_or(0);
        (q > 0).then(|| 0.5 * (q.max(2) - 1) as f64 * self.cell_m)
    }

    /// The same range by plain fixed-step marching on the occupancy grid (one
    /// cell a step): the baseline the sphere trace is measured against.
    pub fn march(&self, ox: f64, oy: f64, dx: f64, dy: f64, max_m: f64) -> f64 {
        let step = self.cell_m;
        let mut t = 0.0;
        while t < max_m {
            if self.is_occupied(ox + t * dx, oy + t * dy) {
                return (t - 0.5 * step).max(0.0);
            }
            t += step;
        }
        max_m
    }

    /// Indices of the cells whose centre is at least `clearance_m` from every
    /// obstacle (where a robot of that radius may stand).
    pub fn free_cells(&self, clearance_m: f64) -> Vec<u32> {
        self.dist
            .iter()
            .enumerate()
            .filter(|(_, &d)| d as f64 >= clearance_m && d > 0.0)
            .map(|(i, _)| i as u32)
            .collect()
    }

    /// The centre of a cell given by index, world metres.
    pub fn cell_center(&self, index: u32) -> [f64; 2] {
        let i = index as usize;
        let (ix, iy) = (i % self.nx, i / self.nx);
        [
            self.origin[0] + (ix as f64 + 0.5) * self.cell_m,
            self.origin[1] + (iy as f64 + 0.5) * self.cell_m,
        ]
    }
}

/// Scratch space of the 1-D squared distance transform.
struct EdtBuffers {
    v: Vec<usize>,
    z: Vec<f64>,
    out: Vec<f64>,
}

impl EdtBuffers {
    fn new(n: usize) -> Self {
        Self {
            v: vec![0; n],
            z: vec![0.0; n + 1],
            out: vec![0.0; n],
        }
    }

    /// Felzenszwalb-Huttenlocher: `out[q] = min_p (q - p)² + f[p]`.
    fn transform(&mut self, f: &[f64]) {
        let n = f.len();
        if n == 0 {
            return;
        }
        let (v, z) = (&mut self.v, &mut self.z);
        let mut k = 0usize;
        v[0] = 0;
        z[0] = f64::NEG_INFINITY;
        z[1] = f64::INFINITY;
        for q in 1..n {
            loop {
                let p = v[k];
                let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64))
                    / (2.0 * (q as f64 - p as f64));
                if s <= z[k] && k > 0 {
                    k -= 1;
                    continue;
                }
                if s <= z[k] {
                    // k == 0: the new parabola replaces the first.
                    v[0] = q;
                    z[0] = f64::NEG_INFINITY;
                    z[1] = f64::INFINITY;
                } else {
                    k += 1;
                    v[k] = q;
                    z[k] = s;
                    z[k + 1] = f64::INFINITY;
                }
                break;
            }
        }
        k = 0;
        for q in 0..n {
            while z[k + 1] < q as f64 {
                k += 1;
            }
            let p = v[k];
            let d = q as f64 - p as f64;
            self.out[q] = d * d + f[p];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edt_matches_brute_force() {
        let map = MapGeometry {
            width_m: 3.0,
            height_m: 2.0,
            wall_m: 0.1,
            polygons: vec![
                vec![[1.0, 0.7], [1.6, 0.9], [1.3, 1.4]],
                vec![[2.2, 1.2], [2.5, 1.2]],
            ],
        };
        let f = DistanceField::build(&map, 0.05).unwrap();
        let occ: Vec<(usize, usize)> = (0..f.ny)
            .flat_map(|iy| (0..f.nx).map(move |ix| (ix, iy)))
            .filter(|&(ix, iy)| f.occupied[iy * f.nx + ix])
            .collect();
        for iy in 0..f.ny {
            for ix in 0..f.nx {
                let best = occ
                    .iter()
                    .map(|&(ox, oy)| {
                        ((ox as f64 - ix as f64).powi(2) + (oy as f64 - iy as f64).powi(2)).sqrt()
                    })
                    .fold(f64::INFINITY, f64::min);
                let want = if f.occupied[iy * f.nx + ix] {
                    0.0
                } else {
                    (best * 0.05 - 0.025).max(0.0)
                };
                let got = f.dist[iy * f.nx + ix] as f64;
                assert!((got - want).abs() < 1e-5, "cell {ix},{iy}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn bad_maps_are_refused() {
        let mut m = MapGeometry {
            width_m: 0.0,
            height_m: 2.0,
            wall_m: 0.1,
            polygons: vec![],
        };
        assert!(DistanceField::build(&m, 0.05).is_err());
        m.width_m = 2.0;
        m.wall_m = 1.0;
        assert!(DistanceField::build(&m, 0.05).is_err());
        m.wall_m = 0.1;
        m.polygons = vec![vec![[f64::NAN, 1.0], [1.0, 1.0], [1.0, 0.5]]];
        assert!(DistanceField::build(&m, 0.05).is_err());
        m.polygons = vec![vec![]];
        assert!(DistanceField::build(&m, 0.05).is_ok());
        assert!(DistanceField::build(&m, -1.0).is_err());
        assert!(DistanceField::build(&m, f64::NAN).is_err());
    }

    #[test]
    fn no_wall_band_still_bounds_the_map() {
        let m = MapGeometry {
            width_m: 2.0,
            height_m: 1.0,
            wall_m: 0.0,
            polygons: vec![],
        };
        let f = DistanceField::build(&m, 0.02).unwrap();
        let r = f.sphere_trace(1.0, 0.5, 1.0, 0.0, 5.0);
        assert!((r - 1.0).abs() < 0.03, "{r}");
    }
}
