//! Planning with replans (seed 4.3.4.6): when no path exists for a safety
//! distance, reduce it by a percentage (20 % unless asked otherwise), never
//! below the minimum, and replan, at most `max_replan` times. Graphs are
//! built once per (map version, radius, safety) and cached.

use std::sync::Arc;
use std::time::Instant;

use guia_map::geom::Point;
use guia_map::Inflation;

use crate::coastal::Coastal;
use crate::search::{self, Query};
use crate::visgraph::{Space, VisGraph};

/// Error codes of the global planner (range 200-299).
pub mod codes {
    pub const NO_PATH: u32 = 201;
    pub const START_BLOCKED: u32 = 202;
    pub const GOAL_BLOCKED: u32 = 203;
    pub const INVALID_REQUEST: u32 = 204;
    pub const MAP_UNAVAILABLE: u32 = 205;
}

/// How a plan ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok,
    NoPath,
    StartBlocked,
    GoalBlocked,
    InvalidRequest,
    MapUnavailable,
}

impl Status {
    /// The name the CLI prints.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NoPath => "no_path",
            Status::StartBlocked => "start_blocked",
            Status::GoalBlocked => "goal_blocked",
            Status::InvalidRequest => "invalid_request",
            Status::MapUnavailable => "map_unavailable",
        }
    }

    /// The error code (0 for Ok).
    pub fn code(self) -> u32 {
        match self {
            Status::Ok => 0,
            Status::NoPath => codes::NO_PATH,
            Status::StartBlocked => codes::START_BLOCKED,
            Status::GoalBlocked => codes::GOAL_BLOCKED,
            Status::InvalidRequest => codes::INVALID_REQUEST,
            Status::MapUnavailable => codes::MAP_UNAVAILABLE,
        }
    }
}

/// The knobs of one plan (metres, percent, count).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanParams {
    pub radius_m: f64,
    pub safety_m: f64,
    pub min_safety_m: f64,
    pub reduce_percent: f64,
    pub max_replan: u32,
}

/// The result of a plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub status: Status,
    pub path: Vec<Point>,
    pub cost_m: f64,
    /// The safety distance of the last attempt (the one the path keeps, when Ok).
    pub safety_m: f64,
    pub replans: u32,
    pub plan_ms: f64,
    pub reason: String,
}

/// Builds the graph of an inflation.
pub fn graph_of(inflation: &Inflation) -> VisGraph {
    let polys: Vec<Vec<Point>> = inflation
        .polygons
        .iter()
        .map(|p| p.points.clone())
        .collect();
    VisGraph::build(Space::new(&polys, inflation.free_lo, inflation.free_hi))
}

impl PlanParams {
    /// Checks the numbers; the reason names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(ok(self.radius_m) && self.radius_m > 0.0) {
            return Err(format!("radius_m = {} must be > 0", self.radius_m));
        }
        if !ok(self.safety_m) || !ok(self.min_safety_m) {
            return Err(format!(
                "safety_m = {} and min_safety_m = {} must be >= 0",
                self.safety_m, self.min_safety_m
            ));
        }
        if !(self.reduce_percent > 0.0 && self.reduce_percent < 100.0) {
            return Err(format!(
                "reduce_percent = {} must be in (0, 100)",
                self.reduce_percent
            ));
        }
        Ok(())
    }
}

/// Plans from `start` to `goal`, asking `graph_for(safety)` for the graph of
/// each safety distance it tries. A failing `graph_for` ends the plan with
/// `MapUnavailable`. The shortest path.
pub fn plan<F>(start: Point, goal: Point, params: &PlanParams, graph_for: F) -> Outcome
where
    F: FnMut(f64) -> Result<Arc<VisGraph>, String>,
{
    plan_with(start, goal, params, None, graph_for)
}

/// [`plan`], and with `coastal` the path of least coastal cost instead of
/// the shortest (see [`crate::coastal`]); `cost_m` is still its length.
pub fn plan_with<F>(
    start: Point,
    goal: Point,
    params: &PlanParams,
    coastal: Option<&Coastal>,
    mut graph_for: F,
) -> Outcome
where
    F: FnMut(f64) -> Result<Arc<VisGraph>, String>,
{
    let t0 = Instant::now();
    let ms = |t0: Instant| t0.elapsed().as_secs_f64() * 1e3;
    let mut out = Outcome {
        status: Status::InvalidRequest,
        path: Vec::new(),
        cost_m: f64::NAN,
        safety_m: params.safety_m,
        replans: 0,
        plan_ms: 0.0,
        reason: String::new(),
    };
    let finite = |p: &Point| p.x.is_finite() && p.y.is_finite();
    if let Err(why) = params
        .validate()
        .and_then(|()| coastal.map_or(Ok(()), Coastal::validate))
    {
        out.reason = why;
        return out;
    }
    if !finite(&start) || !finite(&goal) {
        out.reason = "start and goal must be finite numbers".into();
        return out;
    }
    let mut safety = params.safety_m.max(params.min_safety_m);
    let mut replans = 0;
    let mut last_graph = None;
    loop {
        out.safety_m = safety;
        out.replans = replans;
        let graph = match graph_for(safety) {
            Ok(g) => g,
            Err(why) => {
                out.status = Status::MapUnavailable;
                out.reason = why;
                break;
            }
        };
        let query = query(&graph, &start, &goal, coastal);
        last_graph = Some(graph);
        match query {
            Query::Path(path, cost) => {
                out.status = Status::Ok;
                out.path = path;
                out.cost_m = cost;
                out.reason.clear();
                break;
            }
            Query::StartBlocked(why) => {
                out.status = Status::StartBlocked;
                out.reason = why;
            }
            Query::GoalBlocked(why) => {
                out.status = Status::GoalBlocked;
                out.reason = why;
            }
            Query::NoPath => {
                out.status = Status::NoPath;
                out.reason = format!(
                    "no path with radius {:.3} m + safety {:.3} m",
                    params.radius_m, safety
                );
            }
        }
        if replans >= params.max_replan || safety <= params.min_safety_m {
            if safety <= params.min_safety_m && replans < params.max_replan {
                out.reason.push_str(" (safety already at its minimum)");
            } else {
                out.reason.push_str(&format!(
                    " (after {replans} replan(s); max_replan {})",
                    params.max_replan
                ));
            }
            break;
        }
        safety = (safety * (1.0 - params.reduce_percent / 100.0)).max(params.min_safety_m);
        replans += 1;
    }
    if let (Status::StartBlocked, Some(graph)) = (out.status, last_graph) {
        escape(&graph, start, goal, coastal, &mut out);
    }
    out.plan_ms = ms(t0);
    out
}

/// A start still inside the inflation at the last safety distance tried,
/// but no deeper than that distance (so the robot's body is clear of the
/// obstacle: a visitor stepped up to it, or a dodge brought it near a case):
/// the path begins with the shortest way out of the inflation, then goes on
/// from there. Deeper than that, or with no path from there, it stays
/// `StartBlocked` with its reason.
fn escape(
    graph: &VisGraph,
    start: Point,
    goal: Point,
    coastal: Option<&Coastal>,
    out: &mut Outcome,
) {
    let Some(out_at) = graph.space.nearest_free(&start, out.safety_m) else {
        out.reason.push_str(&format!(
            "; no free point within the safety distance {:.3} m of the start",
            out.safety_m
        ));
        return;
    };
    if let Query::Path(path, cost) = query(graph, &out_at, &goal, coastal) {
        out.status = Status::Ok;
        out.cost_m = cost + (out_at - start).norm();
        out.path = std::iter::once(start).chain(path).collect();
        out.reason = format!(
            "start inside the inflation: leaves it first, {:.3} m to ({:.3}, {:.3})",
            (out_at - start).norm(),
            out_at.x,
            out_at.y
        );
    }
}

/// The shortest path on the graph, or with `coastal` the better of it and
/// the coastal one (its length then the path's).
fn query(graph: &VisGraph, start: &Point, goal: &Point, coastal: Option<&Coastal>) -> Query {
    match (search::query(graph, start, goal), coastal) {
        (Query::Path(path, _), Some(c)) => {
            let path = c.better_path(&graph.space, path);
            let len = path.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            Query::Path(path, len)
        }
        (q, _) => q,
    }
}

/// Graphs by (map version, radius, safety), most recent last, a few kept.
#[derive(Default)]
pub struct GraphCache {
    entries: Vec<((u64, u64, u64), Arc<VisGraph>)>,
}

/// Graphs kept at once (one per safety distance the replans try, and a few more).
pub const CACHE_SIZE: usize = 8;

impl GraphCache {
    /// The cached graph for the key, marked most recent.
    pub fn get(&mut self, version: u64, radius_m: f64, safety_m: f64) -> Option<Arc<VisGraph>> {
        let key = (version, radius_m.to_bits(), safety_m.to_bits());
        let i = self.entries.iter().position(|(k, _)| *k == key)?;
        let e = self.entries.remove(i);
        let g = e.1.clone();
        self.entries.push(e);
        Some(g)
    }

    /// Keeps a graph, forgetting the least recent beyond [`CACHE_SIZE`].
    pub fn insert(&mut self, version: u64, radius_m: f64, safety_m: f64, graph: Arc<VisGraph>) {
        if self.entries.len() >= CACHE_SIZE {
            self.entries.remove(0);
        }
        self.entries
            .push(((version, radius_m.to_bits(), safety_m.to_bits()), graph));
    }

    /// The cached graph or a new one from `make`.
    pub fn get_or_build<F>(
        &mut self,
        version: u64,
        radius_m: f64,
        safety_m: f64,
        make: F,
    ) -> Result<Arc<VisGraph>, String>
    where
        F: FnOnce() -> Result<VisGraph, String>,
    {
        if let Some(g) = self.get(version, radius_m, safety_m) {
            return Ok(g);
        }
        let g = Arc::new(make()?);
        self.insert(version, radius_m, safety_m, g.clone());
        Ok(g)
    }

    /// Forgets everything (the map changed).
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}
