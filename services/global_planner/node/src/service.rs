//! The mesh adapter of the global planner: asks the map service for the
//! inflated polygons of each safety distance it tries, caches their graphs,
//! serves `global_planner/plan` and publishes the paths it finds.

use guia_mesh::keys;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use guia_map::geom::{self, Point};
use guia_map::inflate::{CIRCLE_SIDES, INFLATE_MARGIN_M};
use guia_mesh::{MeshArgs, MeshError, Node, Publisher, Qos};
use guia_proto::common::v1 as pc;
use guia_proto::map::v1 as pm;
use guia_proto::nav::v1 as pn;

use guia_global_planner::coastal::{Coastal, Landmarks};
use guia_global_planner::planner::{self, GraphCache, Outcome, PlanParams, Status};
use guia_global_planner::visgraph::{Space, VisGraph};

/// The service's flags.
#[derive(clap::Parser, Debug)]
#[command(
    name = "guia-global-planner",
    version,
    about = "Global planner: visibility graph + A* on the mesh"
)]
pub struct Args {
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Replans allowed when no path exists (seed `max_replan`).
    #[arg(long, default_value_t = 3)]
    pub max_replan: u32,
    /// Percent the safety distance is reduced by on each replan.
    #[arg(long, default_value_t = 20.0)]
    pub reduce_percent: f64,
    /// Robot radius, metres (a request's radius_m overrides it).
    #[arg(long, default_value_t = 0.20)]
    pub robot_radius_m: f64,
    /// How long to wait for the map service, seconds.
    #[arg(long, default_value_t = 2.0)]
    pub map_timeout_s: f64,
    /// Coastal navigation: the extra cost of a metre driven where the range
    /// sensors see nothing, in metres of path (0: the shortest path).
    #[arg(long, default_value_t = 0.0)]
    pub coastal_weight: f64,
    /// Coastal navigation: a wall or (not glass) case is seen within this
    /// distance of the robot's centre, metres.
    #[arg(long, default_value_t = 1.4)]
    pub coastal_reach_m: f64,
    /// Coastal navigation: the planning grid's cell, metres.
    #[arg(long, default_value_t = 0.2)]
    pub coastal_grid_m: f64,
}

/// The map's polygons for one (radius, safety), as the map service sent them.
struct MapSpace {
    polygons: Vec<Vec<Point>>,
    lo: Point,
    hi: Point,
}

struct Shared {
    node: Node,
    args: Args,
    cache: Mutex<Cache>,
    path: Publisher<pn::Path>,
}

#[derive(Default)]
struct Cache {
    graphs: GraphCache,
    /// Version of the map the cache was built from (0: unknown).
    version: u64,
    safety: Option<pm::SafetyState>,
    /// The map version they were last checked at, the seen surfaces (walls,
    /// cases not of glass) and their coastal cost.
    coastal: Option<(u64, Vec<Vec<Point>>, Arc<Coastal>)>,
}

fn p(pt: &pc::Point2) -> Point {
    Point::new(pt.x_m, pt.y_m)
}

fn pt(p: &Point) -> pc::Point2 {
    pc::Point2 { x_m: p.x, y_m: p.y }
}

impl Shared {
    fn cache(&self) -> MutexGuard<'_, Cache> {
        self.cache.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn fetch(
        &self,
        radius_m: f64,
        safety_m: f64,
    ) -> Result<(u64, MapSpace, pm::SafetyState), String> {
        let req = pm::InflatedRequest {
            radius_m,
            safety_m,
            include_local: false,
        };
        let timeout = Duration::from_secs_f64(self.args.map_timeout_s.max(0.05));
        let reply: pm::InflatedReply = self
            .node
            .query(keys::MAP_INFLATED, &req, timeout)
            .map_err(|e| format!("map service: {e}"))?;
        if let Some(e) = reply.error.as_ref().filter(|e| e.code != 0) {
            return Err(format!("map service error {}: {}", e.code, e.reason));
        }
        let bounds = reply
            .free_bounds
            .as_ref()
            .ok_or("map/inflated reply lacks free_bounds")?;
        let (lo, hi) = geom::bounds(&bounds.points.iter().map(p).collect::<Vec<_>>());
        let polygons = reply
            .polygons
            .iter()
            .map(|poly| geom::to_ccw(&poly.points.iter().map(p).collect::<Vec<_>>()))
            .collect();
        let version = reply.info.as_ref().map_or(0, |i| i.version);
        let safety = reply.safety.unwrap_or(pm::SafetyState {
            global_safety_m: reply.safety_m,
            min_safety_m: 0.0,
            ..Default::default()
        });
        Ok((version, MapSpace { polygons, lo, hi }, safety))
    }

    /// The current safety state, asking the map service when none is known yet.
    fn safety_state(&self, radius_m: f64) -> Result<pm::SafetyState, String> {
        if let Some(s) = self.cache().safety.clone() {
            return Ok(s);
        }
        let (_, _, safety) = self.fetch(radius_m, 0.0)?;
        self.cache().safety = Some(safety.clone());
        Ok(safety)
    }

    /// The coastal cost on the current map (`None` when it is off): asked of
    /// the map service again only when the map's version moved, built again
    /// only when the map's own obstacles changed.
    fn coastal(&self) -> Result<Option<Arc<Coastal>>, String> {
        if self.args.coastal_weight <= 0.0 {
            return Ok(None);
        }
        {
            let cache = self.cache();
            if let Some((checked, _, c)) = &cache.coastal {
                if cache.version != 0 && *checked == cache.version {
                    return Ok(Some(c.clone()));
                }
            }
        }
        let timeout = Duration::from_secs_f64(self.args.map_timeout_s.max(0.05));
        let reply: pm::ObstaclesReply = self
            .node
            .query(
                keys::MAP_OBSTACLES,
                &pm::ObstaclesRequest {
                    include_local: false,
                },
                timeout,
            )
            .map_err(|e| format!("map service: {e}"))?;
        if let Some(e) = reply.error.as_ref().filter(|e| e.code != 0) {
            return Err(format!("map service error {}: {}", e.code, e.reason));
        }
        let info = reply.info.unwrap_or_default();
        let seen: Vec<Vec<Point>> = reply
            .obstacles
            .iter()
            .filter(|o| !o.glass)
            .filter_map(|o| o.polygon.as_ref())
            .map(|poly| poly.points.iter().map(p).collect())
            .collect();
        {
            let mut cache = self.cache();
            if let Some((checked, known, c)) = &mut cache.coastal {
                if *known == seen {
                    *checked = info.version;
                    return Ok(Some(c.clone()));
                }
            }
        }
        let (lo, hi) = (
            Point::new(0.0, 0.0),
            Point::new(info.width_m, info.height_m),
        );
        let walls = Some((
            Point::new(info.wall_m, info.wall_m),
            Point::new(info.width_m - info.wall_m, info.height_m - info.wall_m),
        ));
        let coastal = Arc::new(Coastal {
            landmarks: Landmarks::new(&seen, walls, lo, hi, self.args.coastal_grid_m / 2.0)?,
            reach_m: self.args.coastal_reach_m,
            weight: self.args.coastal_weight,
            grid_m: self.args.coastal_grid_m,
        });
        tracing::info!(
            version = info.version,
            surfaces = seen.len(),
            "coastal cost built"
        );
        self.cache().coastal = Some((info.version, seen, coastal.clone()));
        Ok(Some(coastal))
    }

    fn graph(
        &self,
        radius_m: f64,
        safety_m: f64,
        extra: &[(Point, f64)],
    ) -> Result<Arc<VisGraph>, String> {
        if extra.is_empty() {
            {
                let mut cache = self.cache();
                let version = cache.version;
                if version != 0 {
                    if let Some(g) = cache.graphs.get(version, radius_m, safety_m) {
                        return Ok(g);
                    }
                }
            }
            let (version, space, safety) = self.fetch(radius_m, safety_m)?;
            let graph = Arc::new(VisGraph::build(Space::new(
                &space.polygons,
                space.lo,
                space.hi,
            )));
            tracing::info!(
                version,
                radius_m,
                safety_m,
                nodes = graph.node_count(),
                edges = graph.edge_count(),
                "graph built"
            );
            let mut cache = self.cache();
            if cache.version != version {
                cache.graphs.clear();
                cache.version = version;
            }
            cache.safety = Some(safety);
            cache
                .graphs
                .insert(version, radius_m, safety_m, graph.clone());
            return Ok(graph);
        }
        let (_, mut space, _) = self.fetch(radius_m, safety_m)?;
        let d = radius_m + safety_m + INFLATE_MARGIN_M;
        for (c, r) in extra {
            let outline = geom::circumscribed_polygon(c, *r, CIRCLE_SIDES);
            space.polygons.push(geom::inflate_convex(&outline, d));
        }
        Ok(Arc::new(VisGraph::build(Space::new(
            &space.polygons,
            space.lo,
            space.hi,
        ))))
    }

    fn plan(&self, req: &pn::PlanRequest) -> pn::PlanResult {
        let result = |o: &Outcome, radius_m: f64| {
            let status = match o.status {
                Status::Ok => pn::PlanStatus::Ok,
                Status::NoPath => pn::PlanStatus::NoPath,
                Status::StartBlocked => pn::PlanStatus::StartBlocked,
                Status::GoalBlocked => pn::PlanStatus::GoalBlocked,
                Status::InvalidRequest => pn::PlanStatus::InvalidRequest,
                Status::MapUnavailable => pn::PlanStatus::MapUnavailable,
            };
            pn::PlanResult {
                request_id: req.request_id,
                status: status as i32,
                path: (o.status == Status::Ok).then(|| pn::Path {
                    waypoints: o.path.iter().map(pt).collect(),
                    cost_m: o.cost_m,
                    safety_m: o.safety_m,
                    radius_m,
                    frame: "map".into(),
                }),
                replans: o.replans,
                plan_ms: o.plan_ms,
                error: (o.status != Status::Ok).then(|| pc::Error {
                    code: o.status.code(),
                    reason: o.reason.clone(),
                }),
            }
        };
        let radius_m = if req.radius_m > 0.0 {
            req.radius_m
        } else {
            self.args.robot_radius_m
        };
        let fail = |status: Status, reason: String| {
            result(
                &Outcome {
                    status,
                    path: Vec::new(),
                    cost_m: f64::NAN,
                    safety_m: req.safety_m,
                    replans: 0,
                    plan_ms: 0.0,
                    reason,
                },
                radius_m,
            )
        };
        let (Some(start), Some(goal)) = (req.start.as_ref(), req.goal.as_ref()) else {
            return fail(
                Status::InvalidRequest,
                "the request needs `start` and `goal`".into(),
            );
        };
        let safety = match self.safety_state(radius_m) {
            Ok(s) => s,
            Err(why) => return fail(Status::MapUnavailable, why),
        };
        let params = PlanParams {
            radius_m,
            safety_m: if req.safety_m > 0.0 {
                req.safety_m
            } else {
                safety.global_safety_m
            },
            min_safety_m: safety.min_safety_m,
            reduce_percent: if req.reduce_percent > 0.0 {
                req.reduce_percent
            } else {
                self.args.reduce_percent
            },
            max_replan: if req.no_replan {
                0
            } else if req.max_replan > 0 {
                req.max_replan
            } else {
                self.args.max_replan
            },
        };
        let extra: Vec<(Point, f64)> = req
            .extra_obstacles
            .iter()
            .filter_map(|o| o.center.as_ref().map(|c| (p(c), o.radius_m.max(0.0))))
            .filter(|(c, r)| c.x.is_finite() && c.y.is_finite() && r.is_finite())
            .collect();
        let coastal = match self.coastal() {
            Ok(c) => c,
            Err(why) => return fail(Status::MapUnavailable, why),
        };
        let outcome = planner::plan_with(p(start), p(goal), &params, coastal.as_deref(), |s| {
            self.graph(radius_m, s, &extra)
        });
        tracing::info!(
            request_id = req.request_id,
            requester = %req.requester,
            status = outcome.status.as_str(),
            safety_m = outcome.safety_m,
            replans = outcome.replans,
            plan_ms = outcome.plan_ms,
            reason = %outcome.reason,
            "plan"
        );
        let reply = result(&outcome, radius_m);
        if let Some(path) = &reply.path {
            if let Err(e) = self.path.put(path) {
                tracing::warn!(error = %e, "could not publish global_planner/path");
            }
        }
        reply
    }
}

/// Runs the service until SIGINT/SIGTERM.
pub fn run(args: Args) -> Result<(), String> {
    if !(args.robot_radius_m.is_finite() && args.robot_radius_m > 0.0) {
        return Err(format!(
            "--robot-radius-m={} must be > 0",
            args.robot_radius_m
        ));
    }
    if !(args.reduce_percent > 0.0 && args.reduce_percent < 100.0) {
        return Err(format!(
            "--reduce-percent={} must be in (0, 100)",
            args.reduce_percent
        ));
    }
    for (flag, v, zero_ok) in [
        ("--coastal-weight", args.coastal_weight, true),
        ("--coastal-reach-m", args.coastal_reach_m, false),
        ("--coastal-grid-m", args.coastal_grid_m, false),
    ] {
        if !(v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0))) {
            let bound = if zero_ok { ">= 0" } else { "> 0" };
            return Err(format!("{flag}={v} must be a number {bound}"));
        }
    }
    let node = Node::open("global_planner", &args.mesh).map_err(|e| e.to_string())?;
    let shared = serve(node, args).map_err(|e| e.to_string())?;
    shared.node.wait_for_shutdown().map_err(|e| e.to_string())
}

fn serve(node: Node, args: Args) -> Result<Arc<Shared>, MeshError> {
    let path = node.publisher(keys::GLOBAL_PLANNER_PATH, Qos::Event)?;
    let shared = Arc::new(Shared {
        node,
        args,
        cache: Mutex::new(Cache::default()),
        path,
    });
    let s = shared.clone();
    shared
        .node
        .subscribe_with::<pm::MapChanged, _>(keys::MAP_CHANGED, move |msg| {
            let mut cache = s.cache();
            let version = msg.info.as_ref().map_or(0, |i| i.version);
            if version != cache.version {
                tracing::info!(version, reason = %msg.reason, "map changed: graph cache cleared");
                cache.graphs.clear();
                cache.version = version;
            }
            if msg.safety.is_some() {
                cache.safety = msg.safety;
            }
        })?;
    let s = shared.clone();
    shared
        .node
        .subscribe_with::<pm::SafetyState, _>(keys::MAP_SAFETY_STATE, move |msg| {
            s.cache().safety = Some(msg);
        })?;
    let s = shared.clone();
    shared
        .node
        .queryable::<pn::PlanRequest, pn::PlanResult, _>(keys::GLOBAL_PLANNER_PLAN, move |req| {
            s.plan(&req)
        })?;
    Ok(shared)
}
