//! The mesh adapter: subscriptions feed one event loop that owns the
//! [`Planner`]; its outputs become publications and queries (queries run on
//! their own threads and come back as events, so the loop never blocks).

use guia_local_planner::config::Params;
use guia_local_planner::planner::{Output, Planner, State};
use guia_mesh::keys;
use guia_mesh::{MeshArgs, Node, Publisher, Qos};
use guia_proto::base::v1::{Lease, SensedObstacles, SetpointBatch, SetpointProgress, StopCommand};
use guia_proto::localizer::v1::LocalizedPose;
use guia_proto::map::v1::{
    GridReply, GridRequest, LocalObstacles, MapChanged, SafetyRequest, SafetyState,
};
use guia_proto::nav::v1::{LocalStatus, NavGoal, PlanRequest, PlanResult, Polyline, Preempt};

use crate::convert;
use crate::frames::Rigid;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Flags: the mesh's, then every parameter of [`Params`] (SI units).
#[derive(clap::Parser, Debug)]
#[command(
    name = "guia-local-planner",
    about = "Local planner: setpoints, sensor grid, dodging, blockage."
)]
pub struct Args {
    #[command(flatten)]
    pub mesh: MeshArgs,
    #[arg(long, default_value_t = 0.40)]
    pub point_spacing_m: f64,
    #[arg(long, default_value_t = 2.0)]
    pub sensor_radius_m: f64,
    #[arg(long, default_value_t = 3.0)]
    pub search_radius_m: f64,
    #[arg(long, default_value_t = 0.50)]
    pub overlap_diff_m: f64,
    #[arg(long, default_value_t = 0.10)]
    pub overlap_margin_m: f64,
    #[arg(long, default_value_t = 0.20)]
    pub goal_margin_m: f64,
    #[arg(long, default_value_t = 0.40)]
    pub min_goal_distance_m: f64,
    #[arg(long, default_value_t = 1.50)]
    pub max_deviation_m: f64,
    #[arg(long, default_value_t = 0.60)]
    pub safety_m: f64,
    #[arg(long, default_value_t = 0.05)]
    pub min_safety_m: f64,
    #[arg(long, default_value_t = 20.0)]
    pub reduce_percent: f64,
    #[arg(long, default_value_t = 0.20)]
    pub robot_radius_m: f64,
    #[arg(long, default_value_t = 3)]
    pub max_replan: u32,
    #[arg(long, default_value_t = 20)]
    pub setpoint_list_size: usize,
    #[arg(long, default_value_t = 0.02)]
    pub cell_m: f64,
    #[arg(long, default_value_t = 0.5)]
    pub max_speed_m_s: f64,
    #[arg(long, default_value_t = 0.1)]
    pub min_speed_m_s: f64,
    #[arg(long, default_value_t = 0.5)]
    pub slow_clearance_m: f64,
    #[arg(long, default_value_t = 5.0)]
    pub plan_timeout_s: f64,
    /// Least safety distance kept from sensed obstacles (people), however far it is reduced.
    #[arg(long, default_value_t = 0.15)]
    pub person_gap_m: f64,
    /// A sensed obstacle this close to the braking distance ahead stops the robot at once.
    #[arg(long, default_value_t = 0.10)]
    pub stop_gap_m: f64,
    /// The base's braking deceleration.
    #[arg(long, default_value_t = 0.5)]
    pub brake_decel_m_s2: f64,
    /// Period of the planner's own cycle when no message arrives (retries,
    /// timeouts), while it has a goal; idle, it has no cycle.
    #[arg(long, default_value_t = 0.1)]
    pub cycle_s: f64,
    /// Period of `local_planner/grid` (it is large; the viewer needs a few per second).
    #[arg(long, default_value_t = 0.5)]
    pub grid_period_s: f64,
    /// The base's queue is in its odometry frame: when the localizer's
    /// correction moves it this far where the robot is, the rest of the way
    /// goes down again from the robot.
    #[arg(long, default_value_t = 0.05)]
    pub frame_shift_m: f64,
    /// The lease each setpoint batch carries: the base stops and clears its
    /// queue when this planner has not renewed it (`base/lease`, three times a
    /// lease while it drives) for this long. 0: no lease.
    #[arg(long, default_value_t = 0.25)]
    pub lease_s: f64,
}

impl Args {
    fn params(&self) -> Params {
        Params {
            point_spacing_m: self.point_spacing_m,
            sensor_radius_m: self.sensor_radius_m,
            search_radius_m: self.search_radius_m,
            overlap_diff_m: self.overlap_diff_m,
            overlap_margin_m: self.overlap_margin_m,
            goal_margin_m: self.goal_margin_m,
            min_goal_distance_m: self.min_goal_distance_m,
            max_deviation_m: self.max_deviation_m,
            safety_m: self.safety_m,
            min_safety_m: self.min_safety_m,
            reduce_percent: self.reduce_percent,
            robot_radius_m: self.robot_radius_m,
            max_replan: self.max_replan,
            setpoint_list_size: self.setpoint_list_size,
            cell_m: self.cell_m,
            max_speed_m_s: self.max_speed_m_s,
            min_speed_m_s: self.min_speed_m_s,
            slow_clearance_m: self.slow_clearance_m,
            plan_timeout_s: self.plan_timeout_s,
            person_gap_m: self.person_gap_m,
            stop_gap_m: self.stop_gap_m,
            brake_decel_m_s2: self.brake_decel_m_s2,
        }
    }
}

enum Event {
    Goal(NavGoal),
    Pose(LocalizedPose),
    Obstacles(SensedObstacles),
    Progress(SetpointProgress),
    Preempt(Preempt),
    Safety(SafetyState),
    MapChanged,
    Window(Result<GridReply, String>),
    Plan(u64, Result<PlanResult, String>),
    /// Something worth a debug line and nothing else.
    Note(String),
}

struct Ports {
    setpoints: Publisher<SetpointBatch>,
    lease: Publisher<Lease>,
    lease_s: f64,
    stop: Publisher<StopCommand>,
    status: Publisher<LocalStatus>,
    path: Publisher<Polyline>,
    followed: Publisher<Polyline>,
    grid: Publisher<guia_proto::map::v1::Grid>,
    local_obstacles: Publisher<LocalObstacles>,
    plan_timeout: Duration,
}

fn mesh_err(e: guia_mesh::MeshError) -> String {
    e.to_string()
}

/// Joins the mesh and runs until SIGINT/SIGTERM.
pub fn run(args: Args) -> Result<(), String> {
    let params = args.params();
    params.validate()?;
    if !(args.cycle_s > 0.0 && args.grid_period_s > 0.0 && args.frame_shift_m > 0.0) {
        return Err(format!(
            "--cycle-s={}, --grid-period-s={} and --frame-shift-m={} must be positive",
            args.cycle_s, args.grid_period_s, args.frame_shift_m
        ));
    }
    if !(args.lease_s >= 0.0 && args.lease_s.is_finite()) {
        return Err(format!(
            "--lease-s={} must be a duration (0: no lease)",
            args.lease_s
        ));
    }
    let node = Arc::new(Node::open("local_planner", &args.mesh).map_err(mesh_err)?);
    // Asked on some code paths only (a blockage, a safety change): declared up front.
    node.asks::<PlanRequest, PlanResult>(keys::GLOBAL_PLANNER_PLAN);
    node.asks::<SafetyRequest, SafetyState>(keys::MAP_SAFETY);
    let ports = Ports {
        setpoints: node
            .publisher(keys::BASE_SETPOINTS, Qos::Event)
            .map_err(mesh_err)?,
        lease: node
            .publisher(keys::BASE_LEASE, Qos::Event)
            .map_err(mesh_err)?,
        lease_s: args.lease_s,
        stop: node
            .publisher(keys::BASE_STOP, Qos::Event)
            .map_err(mesh_err)?,
        status: node
            .publisher(keys::LOCAL_PLANNER_STATUS, Qos::Event)
            .map_err(mesh_err)?,
        path: node
            .publisher(keys::LOCAL_PLANNER_PATH, Qos::Stream)
            .map_err(mesh_err)?,
        followed: node
            .publisher(keys::LOCAL_PLANNER_FOLLOWED, Qos::Stream)
            .map_err(mesh_err)?,
        grid: node
            .publisher(keys::LOCAL_PLANNER_GRID, Qos::Stream)
            .map_err(mesh_err)?,
        local_obstacles: node
            .publisher(keys::MAP_LOCAL_OBSTACLES, Qos::Event)
            .map_err(mesh_err)?,
        plan_timeout: Duration::from_secs_f64(args.plan_timeout_s),
    };
    let (tx, rx) = flume::unbounded::<Event>();
    node.forward::<NavGoal, _, _>(keys::LOCAL_PLANNER_GOAL, &tx, Event::Goal)
        .map_err(mesh_err)?;
    node.forward::<LocalizedPose, _, _>(keys::LOCALIZER_POSE, &tx, Event::Pose)
        .map_err(mesh_err)?;
    node.forward::<SensedObstacles, _, _>(keys::SENSORS_OBSTACLES, &tx, Event::Obstacles)
        .map_err(mesh_err)?;
    node.forward::<SetpointProgress, _, _>(keys::BASE_PROGRESS, &tx, Event::Progress)
        .map_err(mesh_err)?;
    node.forward::<Preempt, _, _>(keys::BRAIN_PREEMPT, &tx, Event::Preempt)
        .map_err(mesh_err)?;
    node.forward::<SafetyState, _, _>(keys::MAP_SAFETY_STATE, &tx, Event::Safety)
        .map_err(mesh_err)?;
    // Only a reload changes the map's own obstacles (the window's OBSTACLE
    // cells); the local obstacles and safety distances change it ~2 Hz and
    // would make the map service rasterize a window for nothing each time.
    node.forward::<MapChanged, _, _>(keys::MAP_CHANGED, &tx, |m: MapChanged| {
        if m.reason == "reload" {
            Event::MapChanged
        } else {
            Event::Note(format!("map/changed ({}): window kept", m.reason))
        }
    })
    .map_err(mesh_err)?;
    let loop_node = node.clone();
    let cycle = Duration::from_secs_f64(args.cycle_s);
    let grid_period = Duration::from_secs_f64(args.grid_period_s);
    let frames = Frames::new(args.frame_shift_m);
    std::thread::Builder::new()
        .name("planner".into())
        .spawn(move || {
            event_loop(
                &loop_node,
                &rx,
                &tx,
                Planner::new(params),
                frames,
                &ports,
                (cycle, grid_period),
            )
        })
        .map_err(|e| format!("cannot start the planner thread: {e}"))?;
    tracing::info!("local planner ready");
    node.wait_for_shutdown().map_err(mesh_err)
}

fn event_loop(
    node: &Arc<Node>,
    rx: &flume::Receiver<Event>,
    tx: &flume::Sender<Event>,
    mut planner: Planner,
    mut frames: Frames,
    ports: &Ports,
    (cycle, grid_period): (Duration, Duration),
) {
    let clock = node.clock();
    let mut last_grid = Instant::now();
    let mut lease = Renewal::new(ports.lease_s);
    loop {
        // The cycle runs only while there is a goal (retries, timeouts, the
        // hold of sensed obstacles, the lease's renewal); idle, the loop
        // sleeps until a message.
        let received = if planner.is_active() {
            rx.recv_timeout(lease.wait(&clock, cycle))
        } else {
            rx.recv().map_err(|_| flume::RecvTimeoutError::Disconnected)
        };
        let first = match received {
            Ok(event) => event,
            Err(flume::RecvTimeoutError::Timeout) => {
                let now = clock.now_s();
                for output in planner.tick(now) {
                    execute(node, tx, ports, &mut frames, output, now, None);
                }
                lease.renew_if_due(&ports.lease, planner.is_active(), now);
                continue;
            }
            Err(flume::RecvTimeoutError::Disconnected) => return,
        };
        for event in coalesce(first, rx) {
            let now = clock.now_s();
            // The answer to a sensor frame carries the frame's stamp: a simulator
            // paces itself on it (`sim/v1` "pace"), so a loaded machine slows the
            // accelerated world rather than the planner's reactions in it.
            let frame_s = match &event {
                Event::Obstacles(msg) => Some(msg.stamp_s),
                _ => None,
            };
            for output in handle(&mut planner, &mut frames, event, now) {
                execute(node, tx, ports, &mut frames, output, now, frame_s);
            }
        }
        let now = clock.now_s();
        lease.renew_if_due(&ports.lease, planner.is_active(), now);
        if last_grid.elapsed() >= grid_period {
            if let Some(grid) = planner.grid() {
                last_grid = Instant::now();
                put(&ports.grid, &convert::grid(grid, now));
            }
        }
    }
}

/// The lease of the base's queue, renewed from this loop (not a thread of
/// its own): a loop that hangs stops renewing it, and the base stops.
///
/// Due by mesh time, and by wall time too: an accelerated simulator holds its
/// world at the lease's end until the renewal comes, and a follower's sim
/// clock, extrapolated between clock messages, may have run ahead of it.
struct Renewal {
    lease_s: f64,
    renewed_s: f64,
    renewed_wall: Instant,
}

impl Renewal {
    /// Three renewals a lease: one lost or late still leaves the queue held.
    const PER_LEASE: f64 = 3.0;

    fn new(lease_s: f64) -> Self {
        Self {
            lease_s,
            renewed_s: f64::NEG_INFINITY,
            renewed_wall: Instant::now(),
        }
    }

    fn period_s(&self) -> f64 {
        self.lease_s / Self::PER_LEASE
    }

    /// How long the loop may wait for a message before a renewal is due.
    fn wait(&self, clock: &guia_mesh::Clock, cycle: Duration) -> Duration {
        if self.lease_s <= 0.0 {
            return cycle;
        }
        clock
            .wall_timeout(Duration::from_secs_f64(self.period_s()))
            .map_or(cycle, |w| w.min(cycle))
    }

    fn renew_if_due(&mut self, publisher: &Publisher<Lease>, driving: bool, now: f64) {
        if self.lease_s <= 0.0 || !driving {
            return;
        }
        let period = self.period_s();
        let by_mesh = now - self.renewed_s >= period || now < self.renewed_s;
        let by_wall = self.renewed_wall.elapsed().as_secs_f64() >= period;
        if !(by_mesh || by_wall) {
            return;
        }
        self.renewed_s = now;
        self.renewed_wall = Instant::now();
        put(
            publisher,
            &Lease {
                holder: "local_planner".into(),
                lease_s: self.lease_s,
                stamp_s: now,
            },
        );
    }
}

/// Everything queued, in order, but only the newest pose, progress and
/// obstacles (streams: keep-last, as `proto/KEYS.md` says), so a slow cycle
/// never makes the planner work on stale positions.
fn coalesce(first: Event, rx: &flume::Receiver<Event>) -> Vec<Event> {
    let mut events: Vec<Event> = std::iter::once(first).chain(rx.try_iter()).collect();
    let stream_kind = |e: &Event| match e {
        Event::Pose(_) => 1,
        Event::Progress(_) => 2,
        Event::Obstacles(_) => 3,
        _ => 0,
    };
    let mut seen = [false; 4];
    let mut keep = vec![true; events.len()];
    for (i, e) in events.iter().enumerate().rev() {
        let kind = stream_kind(e);
        if kind != 0 {
            keep[i] = !seen[kind];
            seen[kind] = true;
        }
    }
    let mut flags = keep.into_iter();
    events.retain(|_| flags.next().unwrap_or(true));
    events
}

/// Where the base's odometry frame is on the map, and whether the robot may drive.
struct Frames {
    /// The localizer's latest map-from-odom transform (none before its first pose).
    map_from_odom: Option<Rigid>,
    /// The transform the base's queue was sent with.
    sent_with: Option<Rigid>,
    /// The localizer vouches for its pose (tracking, or odometry only).
    drivable: bool,
    shift_m: f64,
}

impl Frames {
    fn new(shift_m: f64) -> Self {
        Self {
            map_from_odom: None,
            sent_with: None,
            drivable: true,
            shift_m,
        }
    }

    /// A localizer pose: the robot's map point for the planner, and what to do
    /// about the base (stop: the robot is lost; resend: the frame moved under
    /// its queue).
    fn on_pose(
        &mut self,
        planner: &mut Planner,
        localized: convert::Localized,
        now: f64,
    ) -> Vec<Output> {
        self.map_from_odom = Some(localized.map_from_odom);
        let was_drivable = std::mem::replace(&mut self.drivable, localized.drivable);
        if !localized.drivable {
            if was_drivable && planner.is_active() {
                tracing::warn!("the localizer lost the robot: stopping");
                return planner.on_preempt("localization lost", now);
            }
            return Vec::new();
        }
        let mut out = planner.on_pose(localized.robot, now);
        let shifted = self.sent_with.is_some_and(|sent| {
            localized.map_from_odom.shift_at(sent, localized.robot) > self.shift_m
        });
        if shifted && planner.is_active() {
            tracing::debug!("the localizer moved the base's frame: the way goes down again");
            self.sent_with = None;
            out.extend(planner.resend_from_robot(now));
        }
        out
    }

    /// The transform a batch goes down with, or None when it may not.
    fn for_batch(&mut self) -> Option<Rigid> {
        let t = self.map_from_odom.filter(|_| self.drivable)?;
        self.sent_with = Some(t);
        Some(t.inverse())
    }
}

fn handle(planner: &mut Planner, frames: &mut Frames, event: Event, now: f64) -> Vec<Output> {
    let warn = |key: &str, e: String| {
        tracing::warn!(key, error = %e, "ignored an unusable message");
        Vec::new()
    };
    match event {
        Event::Goal(msg) => match convert::goal(&msg) {
            Ok(goal) => {
                tracing::info!(
                    goal_id = goal.id,
                    waypoints = goal.waypoints.len(),
                    sensors = goal.use_sensors,
                    "new goal"
                );
                planner.set_goal(goal, now)
            }
            Err(e) => {
                tracing::warn!(key = keys::LOCAL_PLANNER_GOAL, error = %e, "rejected a goal");
                planner.reject_goal(msg.goal_id, &e, now)
            }
        },
        Event::Pose(msg) => match convert::localized(&msg) {
            Ok(localized) => frames.on_pose(planner, localized, now),
            Err(e) => warn(keys::LOCALIZER_POSE, e),
        },
        Event::Obstacles(msg) => match frames.map_from_odom {
            None => Vec::new(), // nowhere to put them before the localizer's first pose
            Some(t) => match convert::obstacles(&msg, t) {
                Ok(discs) => planner.on_obstacles(&discs, now),
                Err(e) => warn(keys::SENSORS_OBSTACLES, e),
            },
        },
        Event::Progress(msg) => planner.on_progress(msg.batch_id, msg.next_index, msg.idle, now),
        Event::Preempt(msg) => {
            let reason = format!("{:?} {}", msg.reason(), msg.detail);
            planner.on_preempt(reason.trim(), now)
        }
        Event::Safety(msg) => {
            planner.on_safety(msg.local_safety_m, msg.min_safety_m);
            Vec::new()
        }
        Event::MapChanged => {
            planner.map_changed();
            Vec::new()
        }
        Event::Window(Ok(reply)) => match convert::window(&reply) {
            Ok(window) => planner.on_window(window, now),
            Err(e) => {
                tracing::warn!(key = keys::MAP_GRID, error = %e, "ignored an unusable window");
                planner.window_unavailable(now)
            }
        },
        Event::Window(Err(e)) => {
            tracing::debug!(error = %e, "no map window: planning on sensed obstacles only");
            planner.window_unavailable(now)
        }
        Event::Note(text) => {
            tracing::debug!("{text}");
            Vec::new()
        }
        Event::Plan(id, result) => {
            let reply = match result {
                Ok(r) => convert::plan_reply(&r),
                Err(e) => guia_local_planner::planner::PlanReply::Failed(e),
            };
            planner.on_plan_reply(id, reply, now)
        }
    }
}

fn put<M: prost::Message + prost::Name>(publisher: &Publisher<M>, msg: &M) {
    if let Err(e) = publisher.put(msg) {
        tracing::warn!(key = publisher.key(), error = %e, "could not publish");
    }
}

/// `frame_s`: the stamp of the sensor frame the outputs answer, if they do.
fn execute(
    node: &Arc<Node>,
    tx: &flume::Sender<Event>,
    ports: &Ports,
    frames: &mut Frames,
    output: Output,
    now: f64,
    frame_s: Option<f64>,
) {
    match output {
        Output::Setpoints {
            batch_id,
            setpoints,
            replace,
        } => match frames.for_batch() {
            Some(odom_from_map) => put(
                &ports.setpoints,
                &convert::batch(
                    batch_id,
                    &setpoints,
                    replace,
                    (now, ports.lease_s),
                    odom_from_map,
                ),
            ),
            None => tracing::warn!(
                batch_id,
                "not driving: the localizer has no pose to drive on"
            ),
        },
        Output::Stop { reason } => put(
            &ports.stop,
            &StopCommand {
                reason,
                stamp_s: now,
            },
        ),
        Output::Status(report) => {
            let level_blocked = matches!(report.state, State::Blocked | State::Stopped);
            if level_blocked {
                tracing::warn!(state = ?report.state, code = report.error_code, "{}", report.detail);
            } else {
                tracing::info!(state = ?report.state, x = report.at.x, y = report.at.y, "{}", report.detail);
            }
            put(&ports.status, &convert::status(&report));
        }
        Output::LocalPath(points) => put(&ports.path, &convert::polyline(&points, now)),
        Output::Followed(points) => put(&ports.followed, &convert::polyline(&points, now)),
        Output::KeepObstacles(discs) => put(
            &ports.local_obstacles,
            &LocalObstacles {
                obstacles: discs.iter().map(convert::sensed).collect(),
                stamp_s: frame_s.unwrap_or(now),
            },
        ),
        Output::RequestPlan {
            request_id,
            start,
            goal,
            extra,
        } => {
            let request: PlanRequest = convert::plan_request(request_id, start, goal, &extra);
            let timeout = ports.plan_timeout;
            spawn_query(node, tx, move |node| {
                let result = node.query::<PlanRequest, PlanResult>(
                    keys::GLOBAL_PLANNER_PLAN,
                    &request,
                    timeout,
                );
                Event::Plan(request_id, result.map_err(mesh_err))
            });
        }
        Output::RequestWindow {
            center,
            half_size_m,
            cell_m,
        } => {
            let request = GridRequest {
                cell_m,
                whole: false,
                center: Some(convert::point2(center)),
                half_size_m,
            };
            spawn_query(node, tx, move |node| {
                let result = node.query::<GridRequest, GridReply>(
                    keys::MAP_GRID,
                    &request,
                    Duration::from_secs(2),
                );
                Event::Window(result.map_err(mesh_err))
            });
        }
        Output::Safety(change) => {
            let request = convert::safety_request(change);
            spawn_query(node, tx, move |node| {
                match node.query::<_, SafetyState>(
                    keys::MAP_SAFETY,
                    &request,
                    Duration::from_secs(2),
                ) {
                    Ok(state) => Event::Safety(state),
                    Err(e) => Event::Note(format!(
                        "map/safety unanswered, keeping the local value: {e}"
                    )),
                }
            });
        }
    }
}

fn spawn_query(
    node: &Arc<Node>,
    tx: &flume::Sender<Event>,
    ask: impl FnOnce(&Node) -> Event + Send + 'static,
) {
    let (node, tx) = (node.clone(), tx.clone());
    let spawned = std::thread::Builder::new()
        .name("query".into())
        .spawn(move || {
            let _ = tx.send(ask(&node));
        });
    if let Err(e) = spawned {
        tracing::warn!(error = %e, "cannot start a query thread");
    }
}
