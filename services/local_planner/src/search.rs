//! Grid A* (the seed's "búsqueda sobre rejilla", 4.3.3.3).
//!
//! 8-connected, diagonal steps cost `sqrt(2)`, no corner cutting (a
//! diagonal step needs both orthogonal neighbours free, as in the Moving AI
//! benchmarks), octile heuristic (admissible and consistent for that move
//! set, so the first time the goal is taken from the open list its cost is
//! optimal).
//!
//! States are expanded lazily: no graph is built, successors are generated
//! when a cell is expanded, and the per-cell bookkeeping is reused between
//! searches through a generation stamp, so a search costs what it expands,
//! not the size of the grid. A search runs in steps (`begin` + `step`) and
//! can be cancelled between steps or through an `AtomicBool`; when the goal
//! cannot be reached (or the search is stopped) it returns the best partial
//! path: the one to the expanded cell closest to the goal (seed 4.3.3.3).
//!
//! ```
//! use guia_local_planner::search::{BoolGrid, GridSearch, Limits, Status};
//! let grid = BoolGrid::from_rows(&["....", ".##.", "...."]).unwrap();
//! let mut search = GridSearch::new();
//! let result = search.find_path(&grid, (0, 0), (3, 2), &Limits::default()).unwrap();
//! assert_eq!(result.status, Status::Found);
//! assert_eq!(result.path.first(), Some(&(0, 0)));
//! assert_eq!(result.path.last(), Some(&(3, 2)));
//! ```

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering as AtomicOrdering};

/// A cell `(x, y)`: column and row.
pub type Cell = (usize, usize);

/// What the search needs to know about a grid.
pub trait Passable {
    fn width(&self) -> usize;
    fn height(&self) -> usize;
    /// True when the robot may stand on cell `(x, y)` (always in bounds).
    fn is_free(&self, x: usize, y: usize) -> bool;
}

/// A plain row-major grid of free/blocked cells.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BoolGrid {
    width: usize,
    height: usize,
    free: Vec<bool>,
}

impl BoolGrid {
    /// A grid with every cell free.
    pub fn new_free(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            free: vec![true; width * height],
        }
    }

    /// Builds a grid from rows of `.` (free) and any other character
    /// (blocked); row 0 is `y = 0`. Errors name the row that is too short
    /// or too long.
    pub fn from_rows(rows: &[&str]) -> Result<Self, String> {
        let width = rows.first().map_or(0, |r| r.chars().count());
        let mut free = Vec::with_capacity(width * rows.len());
        for (y, row) in rows.iter().enumerate() {
            let n = row.chars().count();
            if n != width {
                return Err(format!("row {y} has {n} cells, row 0 has {width}"));
            }
            free.extend(row.chars().map(|c| c == '.'));
        }
        Ok(Self {
            width,
            height: rows.len(),
            free,
        })
    }

    pub fn set_free(&mut self, x: usize, y: usize, free: bool) {
        if x < self.width && y < self.height {
            self.free[y * self.width + x] = free;
        }
    }
}

impl Passable for BoolGrid {
    fn width(&self) -> usize {
        self.width
    }
    fn height(&self) -> usize {
        self.height
    }
    #[inline]
    fn is_free(&self, x: usize, y: usize) -> bool {
        self.free[y * self.width + x]
    }
}

/// How a search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// `path` reaches the goal and is optimal.
    Found,
    /// Every reachable cell was expanded: `path` is the best partial path.
    Unreachable,
    /// `Limits::max_expansions` was hit: `path` is the best partial path.
    LimitReached,
    /// Cancelled through `Limits::cancel`: `path` is the best partial path.
    Cancelled,
}

/// The outcome of a search.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchResult {
    pub status: Status,
    /// From the start to the goal (`Found`) or to the expanded cell closest
    /// to the goal (otherwise); never empty.
    pub path: Vec<Cell>,
    /// Length of `path` in cells (orthogonal step 1, diagonal `sqrt(2)`).
    pub cost: f64,
    /// Cells expanded (taken from the open list).
    pub expanded: usize,
}

/// Bad arguments to a search.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SearchError {
    /// `which` ("start" or "goal") lies outside the `width x height` grid.
    OutOfBounds {
        which: &'static str,
        cell: Cell,
        width: usize,
        height: usize,
    },
    /// `step` called before `begin`, or after the search ended.
    NotRunning,
}

impl fmt::Display for SearchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::OutOfBounds {
                which,
                cell,
                width,
                height,
            } => write!(
                f,
                "{which} cell ({}, {}) is outside the {width} x {height} grid",
                cell.0, cell.1
            ),
            Self::NotRunning => write!(f, "no search is running (call begin first)"),
        }
    }
}

impl std::error::Error for SearchError {}

/// Limits of one `find_path` call.
#[derive(Default)]
pub struct Limits<'a> {
    /// Stop after expanding this many cells (the seed's fixed-size node pool).
    pub max_expansions: Option<usize>,
    /// Set from any thread to stop the search; checked every 256 expansions.
    pub cancel: Option<&'a AtomicBool>,
}

/// What one `step` call did.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// The budget ran out; call `step` again (or `stop`).
    Running,
    Done(SearchResult),
}

const SQRT_2: f64 = std::f64::consts::SQRT_2;
const NO_PARENT: u32 = u32::MAX;
const CANCEL_CHECK_EVERY: usize = 256;

/// The open list: a radix heap (Ahuja et al. 1990) over the bit patterns
/// of `f` (for non-negative floats the bit order is the numeric order, so
/// keys compare exactly). A* with a consistent heuristic pops `f` in
/// non-decreasing order, which is all a radix heap needs; pushes are O(1)
/// and a pop touches one bucket, far cheaper than a binary heap. Equal keys
/// pop last-in first-out, which goes deep along ties (fewer expansions).
#[derive(Default)]
struct RadixHeap {
    last: u64,
    len: usize,
    buckets: Vec<Vec<(u64, u32)>>,
}

impl RadixHeap {
    fn bucket(&self, key: u64) -> usize {
        (64 - (key ^ self.last).leading_zeros()) as usize
    }

    fn clear(&mut self) {
        if self.buckets.len() != 65 {
            self.buckets = (0..65).map(|_| Vec::new()).collect();
        }
        for b in &mut self.buckets {
            b.clear();
        }
        self.last = 0;
        self.len = 0;
    }

    fn push(&mut self, f: f64, index: u32) {
        // Rounding can put a successor's f one ulp below its parent's;
        // such a key is, for the search, equal to the last one popped.
        let key = f.to_bits().max(self.last);
        let b = self.bucket(key);
        self.buckets[b].push((key, index));
        self.len += 1;
    }

    fn pop(&mut self) -> Option<(f64, u32)> {
        if self.len == 0 {
            return None;
        }
        if self.buckets[0].is_empty() {
            let b = (1..65).find(|&b| !self.buckets[b].is_empty())?;
            let bucket = std::mem::take(&mut self.buckets[b]);
            self.last = bucket.iter().map(|&(k, _)| k).min()?;
            for &(k, i) in &bucket {
                let nb = self.bucket(k);
                self.buckets[nb].push((k, i));
            }
            // Give the emptied bucket its allocation back.
            let mut bucket = bucket;
            bucket.clear();
            self.buckets[b] = bucket;
        }
        let (key, index) = self.buckets[0].pop()?;
        self.len -= 1;
        Some((f64::from_bits(key), index))
    }
}

/// Per-cell bookkeeping, one cache line access per neighbour.
#[derive(Clone, Copy, Default)]
struct Node {
    g: f64,
    parent: u32,
    /// `2 * generation` when seen in this search, `+ 1` once closed.
    stamp: u32,
}

/// A reusable grid A*. Keep one per thread and call it many times: its
/// buffers grow to the largest grid seen and are never cleared in full.
#[derive(Default)]
pub struct GridSearch {
    generation: u32,
    nodes: Vec<Node>,
    heap: RadixHeap,
    run: Option<Run>,
}

struct Run {
    width: usize,
    height: usize,
    start: usize,
    goal: usize,
    expanded: usize,
    best: usize,
    best_h: f64,
}

fn octile(ax: usize, ay: usize, bx: usize, by: usize) -> f64 {
    let dx = ax.abs_diff(bx) as f64;
    let dy = ay.abs_diff(by) as f64;
    let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
    hi - lo + SQRT_2 * lo
}

impl GridSearch {
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs a whole search from `start` to `goal`.
    pub fn find_path<G: Passable>(
        &mut self,
        grid: &G,
        start: Cell,
        goal: Cell,
        limits: &Limits<'_>,
    ) -> Result<SearchResult, SearchError> {
        self.begin(grid, start, goal)?;
        loop {
            if let Some(flag) = limits.cancel {
                if flag.load(AtomicOrdering::Relaxed) {
                    return self.stop(Status::Cancelled);
                }
            }
            let mut budget = CANCEL_CHECK_EVERY;
            if let Some(max) = limits.max_expansions {
                let done = self.run.as_ref().map_or(0, |r| r.expanded);
                if done >= max {
                    return self.stop(Status::LimitReached);
                }
                budget = budget.min(max - done);
            }
            if let Step::Done(result) = self.step(grid, budget)? {
                return Ok(result);
            }
        }
    }

    /// Starts a search. The start cell counts as free even when it is not
    /// (the robot is standing on it).
    pub fn begin<G: Passable>(
        &mut self,
        grid: &G,
        start: Cell,
        goal: Cell,
    ) -> Result<(), SearchError> {
        let (width, height) = (grid.width(), grid.height());
        for (which, cell) in [("start", start), ("goal", goal)] {
            if cell.0 >= width || cell.1 >= height {
                return Err(SearchError::OutOfBounds {
                    which,
                    cell,
                    width,
                    height,
                });
            }
        }
        let cells = width * height;
        if self.nodes.len() < cells {
            self.nodes.resize(cells, Node::default());
        }
        self.generation += 1;
        if self.generation >= u32::MAX / 2 {
            // After two billion searches stale stamps could match: reset.
            self.nodes.fill(Node::default());
            self.generation = 1;
        }
        self.heap.clear();
        let start_index = start.1 * width + start.0;
        let goal_index = goal.1 * width + goal.0;
        let h = octile(start.0, start.1, goal.0, goal.1);
        self.nodes[start_index] = Node {
            g: 0.0,
            parent: NO_PARENT,
            stamp: 2 * self.generation,
        };
        self.heap.push(h, start_index as u32);
        self.run = Some(Run {
            width,
            height,
            start: start_index,
            goal: goal_index,
            expanded: 0,
            best: start_index,
            best_h: h,
        });
        Ok(())
    }

    /// Expands at most `budget` cells.
    pub fn step<G: Passable>(&mut self, grid: &G, budget: usize) -> Result<Step, SearchError> {
        let Some(run) = self.run.as_mut() else {
            return Err(SearchError::NotRunning);
        };
        let (width, height) = (run.width, run.height);
        let (seen, closed) = (2 * self.generation, 2 * self.generation + 1);
        let (goal_x, goal_y) = (run.goal % width, run.goal / width);
        let nodes = &mut self.nodes;
        let heap = &mut self.heap;
        for _ in 0..budget {
            let Some((f, index)) = heap.pop() else {
                return self.stop(Status::Unreachable).map(Step::Done);
            };
            let index = index as usize;
            let node = &mut nodes[index];
            if node.stamp == closed {
                continue; // a stale duplicate: this cell was closed cheaper
            }
            node.stamp = closed;
            let g = node.g;
            run.expanded += 1;
            if index == run.goal {
                run.best = index;
                return self.stop(Status::Found).map(Step::Done);
            }
            let (x, y) = (index % width, index / width);
            let h = f - g;
            if h < run.best_h {
                run.best_h = h;
                run.best = index;
            }
            let left = x > 0 && grid.is_free(x - 1, y);
            let right = x + 1 < width && grid.is_free(x + 1, y);
            let down = y > 0 && grid.is_free(x, y - 1);
            let up = y + 1 < height && grid.is_free(x, y + 1);
            let mut relax = |nx: usize, ny: usize, step: f64| {
                let n = ny * width + nx;
                let next = &mut nodes[n];
                let ng = g + step;
                if next.stamp == closed || (next.stamp == seen && next.g <= ng) {
                    return;
                }
                *next = Node {
                    g: ng,
                    parent: index as u32,
                    stamp: seen,
                };
                heap.push(ng + octile(nx, ny, goal_x, goal_y), n as u32);
            };
            if left {
                relax(x - 1, y, 1.0);
            }
            if right {
                relax(x + 1, y, 1.0);
            }
            if down {
                relax(x, y - 1, 1.0);
            }
            if up {
                relax(x, y + 1, 1.0);
            }
            if left && down && grid.is_free(x - 1, y - 1) {
                relax(x - 1, y - 1, SQRT_2);
            }
            if right && down && grid.is_free(x + 1, y - 1) {
                relax(x + 1, y - 1, SQRT_2);
            }
            if left && up && grid.is_free(x - 1, y + 1) {
                relax(x - 1, y + 1, SQRT_2);
            }
            if right && up && grid.is_free(x + 1, y + 1) {
                relax(x + 1, y + 1, SQRT_2);
            }
        }
        Ok(Step::Running)
    }

    /// Ends the running search with `status`, returning the path to the goal
    /// (when found) or the best partial path.
    pub fn stop(&mut self, status: Status) -> Result<SearchResult, SearchError> {
        let Some(run) = self.run.take() else {
            return Err(SearchError::NotRunning);
        };
        let end = if status == Status::Found {
            run.goal
        } else {
            run.best
        };
        let mut path = Vec::new();
        let mut at = end as u32;
        while at != NO_PARENT {
            let i = at as usize;
            path.push((i % run.width, i / run.width));
            if i == run.start {
                break;
            }
            at = self.nodes[i].parent;
        }
        path.reverse();
        Ok(SearchResult {
            status,
            path,
            cost: self.nodes[end].g,
            expanded: run.expanded,
        })
    }
}

/// Length of a cell path (orthogonal 1, diagonal `sqrt(2)`).
pub fn path_cost(path: &[Cell]) -> f64 {
    path.windows(2)
        .map(|w| {
            if w[0].0 != w[1].0 && w[0].1 != w[1].1 {
                SQRT_2
            } else {
                1.0
            }
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valid_moves(grid: &BoolGrid, path: &[Cell]) -> bool {
        path.windows(2).all(|w| {
            let (a, b) = (w[0], w[1]);
            let (dx, dy) = (a.0.abs_diff(b.0), a.1.abs_diff(b.1));
            let step_ok = dx <= 1 && dy <= 1 && dx + dy > 0 && grid.is_free(b.0, b.1);
            let corner_ok = dx + dy < 2 || (grid.is_free(a.0, b.1) && grid.is_free(b.0, a.1));
            step_ok && corner_ok
        })
    }

    #[test]
    fn open_floor_diagonal_is_octile() {
        let grid = BoolGrid::new_free(10, 10);
        let r = GridSearch::new()
            .find_path(&grid, (0, 0), (9, 5), &Limits::default())
            .unwrap();
        assert_eq!(r.status, Status::Found);
        assert!((r.cost - (4.0 + 5.0 * SQRT_2)).abs() < 1e-9);
        assert!((path_cost(&r.path) - r.cost).abs() < 1e-9);
    }

    #[test]
    fn no_corner_cutting() {
        // Going from (0,0) to (1,1) diagonally would cut the corner of (1,0).
        let grid = BoolGrid::from_rows(&[".#", ".."]).unwrap();
        let r = GridSearch::new()
            .find_path(&grid, (0, 0), (1, 1), &Limits::default())
            .unwrap();
        assert_eq!(r.path, vec![(0, 0), (0, 1), (1, 1)]);
        assert!((r.cost - 2.0).abs() < 1e-12);
    }

    #[test]
    fn wall_detour_is_valid_and_optimal() {
        let grid = BoolGrid::from_rows(&[".....", "####.", ".....", ".####", "....."]).unwrap();
        let r = GridSearch::new()
            .find_path(&grid, (0, 0), (4, 4), &Limits::default())
            .unwrap();
        assert_eq!(r.status, Status::Found);
        assert!(valid_moves(&grid, &r.path));
        // 4 east, 2 north (no cutting at the wall ends), 4 west, 2 north, 4 east.
        assert!((r.cost - 16.0).abs() < 1e-9, "cost {}", r.cost);
    }

    #[test]
    fn unreachable_returns_best_partial_path() {
        let grid = BoolGrid::from_rows(&["...#.", "...#.", "...#."]).unwrap();
        let r = GridSearch::new()
            .find_path(&grid, (0, 1), (4, 1), &Limits::default())
            .unwrap();
        assert_eq!(r.status, Status::Unreachable);
        assert_eq!(r.path.first(), Some(&(0, 1)));
        assert_eq!(
            r.path.last(),
            Some(&(2, 1)),
            "closest reachable cell to the goal"
        );
        assert_eq!(r.expanded, 9);
    }

    #[test]
    fn start_is_its_own_path_when_boxed_in() {
        let grid = BoolGrid::from_rows(&["###", "#.#", "###"]).unwrap();
        let r = GridSearch::new()
            .find_path(&grid, (1, 1), (0, 0), &Limits::default())
            .unwrap();
        assert_eq!(r.status, Status::Unreachable);
        assert_eq!(r.path, vec![(1, 1)]);
        assert_eq!(r.cost, 0.0);
    }

    #[test]
    fn expansion_limit_and_cancel_stop_early() {
        let grid = BoolGrid::new_free(100, 100);
        let mut search = GridSearch::new();
        let limits = Limits {
            max_expansions: Some(10),
            cancel: None,
        };
        let r = search.find_path(&grid, (0, 0), (99, 99), &limits).unwrap();
        assert_eq!(r.status, Status::LimitReached);
        assert_eq!(r.expanded, 10);
        assert!(r.path.len() > 1, "partial path moves towards the goal");

        let flag = AtomicBool::new(true);
        let limits = Limits {
            max_expansions: None,
            cancel: Some(&flag),
        };
        let r = search.find_path(&grid, (0, 0), (99, 99), &limits).unwrap();
        assert_eq!(r.status, Status::Cancelled);
        assert_eq!(r.path, vec![(0, 0)]);
    }

    #[test]
    fn stepping_matches_a_whole_search_and_buffers_are_reused() {
        let grid =
            BoolGrid::from_rows(&["......", ".####.", "......", "#####.", "......"]).unwrap();
        let mut search = GridSearch::new();
        let whole = search
            .find_path(&grid, (0, 4), (0, 0), &Limits::default())
            .unwrap();
        search.begin(&grid, (0, 4), (0, 0)).unwrap();
        let stepped = loop {
            if let Step::Done(r) = search.step(&grid, 3).unwrap() {
                break r;
            }
        };
        assert_eq!(whole, stepped);
        assert_eq!(search.step(&grid, 1), Err(SearchError::NotRunning));
    }

    #[test]
    fn out_of_bounds_is_an_error_naming_the_cell() {
        let grid = BoolGrid::new_free(4, 3);
        let err = GridSearch::new().find_path(&grid, (0, 0), (4, 1), &Limits::default());
        let err = err.unwrap_err();
        assert_eq!(
            err.to_string(),
            "goal cell (4, 1) is outside the 4 x 3 grid"
        );
    }

    #[test]
    fn blocked_start_still_searches() {
        let mut grid = BoolGrid::new_free(5, 1);
        grid.set_free(0, 0, false);
        let r = GridSearch::new()
            .find_path(&grid, (0, 0), (4, 0), &Limits::default())
            .unwrap();
        assert_eq!(r.status, Status::Found);
        assert_eq!(r.cost, 4.0);
    }
}
