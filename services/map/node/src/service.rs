//! The mesh adapter of the map service: serves the queryables and publishes
//! changes. The conversions are in [`crate::convert`]; all logic is in
//! `guia_map::state`.

use guia_mesh::keys;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use guia_map::local::Sighting;
use guia_map::safety::Scope;
use guia_map::state::{ChangeReason, Config, MapState};
use guia_map::Point;
use guia_mesh::{MeshArgs, MeshError, Node, Publisher, Qos};
use guia_proto::common::v1 as pc;
use guia_proto::map::v1 as pm;

use crate::convert::{
    codes, error, grid_reply, inflated_reply, info, obstacles_reply, safety_request, safety_state,
    tour_reply,
};

/// The service's flags.
#[derive(clap::Parser, Debug)]
#[command(
    name = "guia-map",
    version,
    about = "Map service: the seed's map and tour on the mesh"
)]
pub struct Args {
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Map file (seed XML).
    #[arg(long)]
    pub map: PathBuf,
    /// Tour file (seed XML), reread on every `map/tour` request.
    #[arg(long)]
    pub tour: Option<PathBuf>,
    /// Robot radius, metres (seed `engrosado`).
    #[arg(long, default_value_t = 0.20)]
    pub robot_radius_m: f64,
    /// Default global safety distance, metres (seed `seguridad`).
    #[arg(long, default_value_t = 0.60)]
    pub safety_m: f64,
    /// Default local safety distance, metres.
    #[arg(long, default_value_t = 0.60)]
    pub local_safety_m: f64,
    /// Minimum safety distance any reduction stops at, metres.
    #[arg(long, default_value_t = 0.04)]
    pub min_safety_m: f64,
    /// Grid cell size, metres (seed `celdacm`).
    #[arg(long, default_value_t = 0.10)]
    pub cell_m: f64,
    /// Updates a local obstacle survives unseen (seed `factor_olvido`).
    #[arg(long, default_value_t = 10)]
    pub forget_cycles: u32,
    /// Accept safety-distance change requests (seed `acepta_peticiones`).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub accept_requests: bool,
    /// Accept sensed obstacles on `map/local_obstacles` (seed `acepta_obstaculos`).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub accept_obstacles: bool,
    /// How often to check the map file for changes and reload it, seconds (0: never).
    #[arg(long, default_value_t = 1.0)]
    pub reload_check_s: f64,
}

impl Args {
    /// The model's configuration.
    pub fn config(&self) -> Config {
        Config {
            map_path: self.map.clone(),
            tour_path: self.tour.clone(),
            robot_radius_m: self.robot_radius_m,
            safety_m: self.safety_m,
            local_safety_m: self.local_safety_m,
            min_safety_m: self.min_safety_m,
            cell_m: self.cell_m,
            forget_cycles: self.forget_cycles,
        }
    }
}

struct Shared {
    state: Mutex<MapState>,
    changed: Publisher<pm::MapChanged>,
    safety: Publisher<pm::SafetyState>,
    incidents: Publisher<pc::Incident>,
    clock: Arc<guia_mesh::Clock>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, MapState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn announce(&self, state: &MapState, reason: ChangeReason) {
        let msg = pm::MapChanged {
            info: Some(info(state)),
            reason: reason.as_str().into(),
            safety: Some(safety_state(state, false)),
        };
        if let Err(e) = self.changed.put(&msg) {
            tracing::warn!(error = %e, "could not publish map/changed");
        }
    }
}

/// After start, the map is announced on `map/changed` this much later (wall).
const ANNOUNCE_AFTER: Duration = Duration::from_millis(500);

/// Runs the service until SIGINT/SIGTERM. Refuses to start on a broken map.
pub fn run(args: Args) -> Result<(), String> {
    let config = args.config();
    config.validate().map_err(|e| e.to_string())?;
    let (mut state, warnings) =
        MapState::open(config).map_err(|e| format!("refusing to start: {e}"))?;
    // Versions go on from one run of the service to the next: a client that
    // held the last run's version sees a new one after a restart.
    state.version = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(1, |d| d.as_millis() as u64);
    let node = Node::open("map", &args.mesh).map_err(|e| e.to_string())?;
    for w in &warnings {
        tracing::warn!("{w}");
    }
    tracing::info!(
        map = %state.map.source_path,
        obstacles = state.map.obstacles.len(),
        glass = state.features.glass.iter().filter(|g| **g).count(),
        beacons = state.features.beacons.len(),
        width_m = state.map.width_m,
        height_m = state.map.height_m,
        "map loaded"
    );
    serve(&node, state, &args).map_err(|e| e.to_string())?;
    node.wait_for_shutdown().map_err(|e| e.to_string())
}

fn serve(node: &Node, state: MapState, args: &Args) -> Result<(), MeshError> {
    let shared = Arc::new(Shared {
        state: Mutex::new(state),
        changed: node.publisher(keys::MAP_CHANGED, Qos::Event)?,
        safety: node.publisher(keys::MAP_SAFETY_STATE, Qos::Event)?,
        incidents: node.publisher(keys::INCIDENTS, Qos::Event)?,
        clock: node.clock(),
    });
    let s = shared.clone();
    node.queryable::<pm::ObstaclesRequest, pm::ObstaclesReply, _>(
        keys::MAP_OBSTACLES,
        move |req| obstacles_reply(&s.lock(), &req),
    )?;
    let s = shared.clone();
    node.queryable::<pm::InflatedRequest, pm::InflatedReply, _>(keys::MAP_INFLATED, move |req| {
        inflated_reply(&s.lock(), &req)
    })?;
    let s = shared.clone();
    node.queryable::<pm::GridRequest, pm::GridReply, _>(keys::MAP_GRID, move |req| {
        let stamp = s.clock.now_s();
        grid_reply(&mut s.lock(), &req, stamp)
    })?;
    let s = shared.clone();
    node.queryable::<pm::TourRequest, pm::TourReply, _>(keys::MAP_TOUR, move |req| {
        tour_reply(&s.lock(), &req)
    })?;
    let s = shared.clone();
    let accept_requests = args.accept_requests;
    node.queryable::<pm::SafetyRequest, pm::SafetyState, _>(keys::MAP_SAFETY, move |req| {
        let mut state = s.lock();
        let fail = |state: &MapState, code: u32, why: String| pm::SafetyState {
            error: error(code, why),
            ..safety_state(state, false)
        };
        if !accept_requests {
            return fail(
                &state,
                codes::REFUSED,
                "this map service does not accept requests (--accept-requests=false)".into(),
            );
        }
        let (scope, change) = match safety_request(&req) {
            Ok(v) => v,
            Err(why) => return fail(&state, codes::BAD_REQUEST, why),
        };
        let version = state.version;
        match state.change_safety(scope, change) {
            Ok(clamped) => {
                let reply = safety_state(&state, clamped);
                if state.version != version {
                    let reason = match scope {
                        Scope::Global => ChangeReason::GlobalSafety,
                        Scope::Local => ChangeReason::LocalSafety,
                    };
                    tracing::info!(
                        global_m = state.safety.global_m,
                        local_m = state.safety.local_m,
                        clamped,
                        "safety changed"
                    );
                    if let Err(e) = s.safety.put(&reply) {
                        tracing::warn!(error = %e, "could not publish map/safety_state");
                    }
                    s.announce(&state, reason);
                }
                reply
            }
            Err(e) => fail(&state, codes::BAD_REQUEST, e.to_string()),
        }
    })?;
    if args.accept_obstacles {
        let s = shared.clone();
        node.subscribe_with::<pm::LocalObstacles, _>(keys::MAP_LOCAL_OBSTACLES, move |msg| {
            let sightings: Vec<Sighting> = msg
                .obstacles
                .iter()
                .filter_map(|o| {
                    o.center.as_ref().map(|c| Sighting {
                        center: Point::new(c.x_m, c.y_m),
                        radius_m: o.radius_m,
                        id: o.id,
                    })
                })
                .collect();
            let mut state = s.lock();
            if state.insert_local(&sightings) {
                s.announce(&state, ChangeReason::LocalObstacles);
            }
        })?;
    }
    // Announced as a reload once the mesh has had time to match the subscribers
    // (a restarted map service: the planners, the localizer and the viewer
    // fetch the map again, and the safety distances are the file's again).
    let s = shared.clone();
    std::thread::Builder::new()
        .name("map-announce".into())
        .spawn(move || {
            std::thread::sleep(ANNOUNCE_AFTER);
            let state = s.lock();
            tracing::info!(version = state.version, "map announced");
            s.announce(&state, ChangeReason::Reload);
        })
        .map_err(|e| MeshError::Config(format!("cannot start the announce thread: {e}")))?;
    if args.reload_check_s > 0.0 {
        let s = shared.clone();
        let period = Duration::from_secs_f64(args.reload_check_s);
        let path = args.map.clone();
        std::thread::Builder::new()
            .name("map-reload".into())
            .spawn(move || watch(&s, &path, period))
            .map_err(|e| MeshError::Config(format!("cannot start the reload thread: {e}")))?;
    }
    Ok(())
}

fn modified(path: &PathBuf) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// Reloads the map when its file changes; a broken file keeps the old map.
fn watch(shared: &Shared, path: &PathBuf, period: Duration) {
    let mut last = modified(path);
    loop {
        std::thread::sleep(period);
        let now = modified(path);
        if now == last {
            continue;
        }
        last = now;
        let mut state = shared.lock();
        match state.reload() {
            Ok(warnings) => {
                for w in &warnings {
                    tracing::warn!("{w}");
                }
                tracing::info!(version = state.version, "map reloaded");
                shared.announce(&state, ChangeReason::Reload);
            }
            Err(e) => {
                tracing::error!("reload failed, keeping the old map: {e}");
                let incident = pc::Incident {
                    kind: "map_reload_failed".into(),
                    detail: e.to_string(),
                    source: "map".into(),
                    stamp_s: shared.clock.now_s(),
                    severity: pc::Severity::Error as i32,
                    error: error(codes::BAD_FILE, e.to_string()),
                    ..Default::default()
                };
                if let Err(e) = shared.incidents.put(&incident) {
                    tracing::warn!(error = %e, "could not publish the incident");
                }
            }
        }
    }
}
