//! The mesh adapter: subscriptions feed one event loop that owns the filter;
//! what it estimates becomes `localizer/pose`, `localizer/state`,
//! `localizer/particles` and incidents.
//!
//! Data flow: `base/odom` moves the particles and gives every pose out (the
//! map pose of that odometry pose); `sensors/range` and `sensors/beacons`
//! weigh them against the map (`map/obstacles`, fetched at start and on a
//! reload); `localizer/initialize` is the operator's set pose or a global
//! localization.

use guia_localizer::{Localizer, Mode, Params, Pose, UpdateReport};
use guia_mesh::keys;
use guia_mesh::{MeshArgs, Node, Publisher, Qos};
use guia_proto::base::v1::{BeaconRanges, RangeScan};
use guia_proto::common::v1::{self as common, Incident, Pose2D, Severity};
use guia_proto::localizer::v1::{
    initialize::How, Initialize, LocalizedPose, LocalizerMode, LocalizerState, Particles,
};
use guia_proto::map::v1::{MapChanged, ObstaclesReply, ObstaclesRequest};
use std::collections::HashSet;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::convert::{self, SensedMap};
use crate::params;

/// Error codes (localizer 1000-1099).
mod code {
    pub const LOST: u32 = 1001;
    pub const RELOCALIZING: u32 = 1002;
    pub const BAD_MAP: u32 = 1010;
    pub const UNKNOWN_BEACON: u32 = 1011;
    pub const REFUSED: u32 = 1020;
}

/// Flags: the mesh's, the service's, and `--param` for every number of the filter.
#[derive(clap::Parser, Debug)]
#[command(
    name = "guia-localizer",
    about = "Localizer: Monte-Carlo localization of the base's odometry against the map."
)]
pub struct Args {
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// `mcl`: particles against the map. `odometry`: the seed's way, the
    /// odometry from the last pose the operator set (for comparison).
    #[arg(long, default_value = "mcl", value_parser = ["mcl", "odometry"])]
    pub method: String,
    /// Map pose `X,Y,YAW` of the robot at its first odometry pose; by
    /// default the odometry frame is the map's at power-up.
    #[arg(long, allow_hyphen_values = true)]
    pub initial_pose: Option<String>,
    /// Spread of the particles about a pose set (start, operator).
    #[arg(long, default_value_t = 0.10)]
    pub initial_std_xy_m: f64,
    #[arg(long, default_value_t = 0.10)]
    pub initial_std_yaw_rad: f64,
    /// The range sensors sit on the rim, this far from the centre.
    #[arg(long, default_value_t = 0.20)]
    pub robot_radius_m: f64,
    /// Seed of the filter's random numbers (runs are repeatable).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// How long to wait for the map service at start.
    #[arg(long, default_value_t = 30.0)]
    pub map_wait_s: f64,
    /// Period of `localizer/particles` (wall seconds) and how many at most.
    #[arg(long, default_value_t = 0.5)]
    pub particles_period_s: f64,
    #[arg(long, default_value_t = 300)]
    pub max_viewer_particles: usize,
    /// `localizer/state` goes out on every change and at this period (wall seconds).
    #[arg(long, default_value_t = 2.0)]
    pub state_period_s: f64,
    /// The range sensors see glass cases too (the simulator's perfect world).
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub see_glass: bool,
    /// Fuse `sensors/beacons` where the map declares beacons (false: ignore them).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub beacons: bool,
    /// Numbers of the filter, `NAME=VALUE` (repeatable, or comma-separated):
    /// min_particles, max_particles, alpha1..alpha4, sigma_hit_m, lost_after_s, ...
    #[arg(long = "param", value_delimiter = ',')]
    pub params: Vec<String>,
}

fn parse_pose(text: &str) -> Result<Pose, String> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--initial-pose {text:?}: {e}"))?;
    match parts.as_slice() {
        [x, y, yaw] if parts.iter().all(|v| v.is_finite()) => Ok(Pose::new(*x, *y, *yaw)),
        _ => Err(format!("--initial-pose {text:?}: expected X,Y,YAW")),
    }
}

enum Event {
    Odom(Pose2D),
    Scan(RangeScan),
    Beacons(BeaconRanges),
    Init(Initialize),
    Map(Result<SensedMap, String>),
}

struct Ports {
    pose: Publisher<LocalizedPose>,
    state: Publisher<LocalizerState>,
    particles: Publisher<Particles>,
    incidents: Publisher<Incident>,
}

fn mesh_err(e: guia_mesh::MeshError) -> String {
    e.to_string()
}

/// The filter, or the seed's odometry-only pose.
enum Filter {
    Mcl(Box<Localizer>),
    /// Map from odom, from the last pose set (none before the first odometry).
    Odometry(Option<Pose>),
}

/// The last range update's figures, for `localizer/state`.
#[derive(Default)]
struct Figures {
    match_score: f64,
    used_beams: u32,
    skipped_beams: u32,
}

struct Service {
    filter: Filter,
    map: SensedMap,
    initial: Option<Pose>,
    std_xy_m: f64,
    std_yaw_rad: f64,
    robot_radius_m: f64,
    use_beacons: bool,
    last_odom: Option<Pose>,
    /// The mode last published, and why.
    mode: LocalizerMode,
    reason: String,
    figures: Figures,
    beacons_used: u32,
    unknown_beacons: HashSet<String>,
    seq: u64,
}

/// Joins the mesh and runs until SIGINT/SIGTERM.
pub fn run(args: Args) -> Result<(), String> {
    let mut filter_params = Params {
        robot_radius_m: args.robot_radius_m,
        ..Params::default()
    };
    params::apply(&mut filter_params, &args.params)?;
    filter_params.validate().map_err(|e| e.to_string())?;
    let initial = args.initial_pose.as_deref().map(parse_pose).transpose()?;
    let positive = [
        ("--initial-std-xy-m", args.initial_std_xy_m),
        ("--initial-std-yaw-rad", args.initial_std_yaw_rad),
        ("--robot-radius-m", args.robot_radius_m),
        ("--map-wait-s", args.map_wait_s),
        ("--particles-period-s", args.particles_period_s),
        ("--state-period-s", args.state_period_s),
    ];
    if let Some((name, v)) = positive.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        return Err(format!("{name}={v} must be positive"));
    }
    let node = Arc::new(Node::open("localizer", &args.mesh).map_err(mesh_err)?);
    let ports = Ports {
        pose: node
            .publisher(keys::LOCALIZER_POSE, Qos::Stream)
            .map_err(mesh_err)?,
        state: node
            .publisher(keys::LOCALIZER_STATE, Qos::Event)
            .map_err(mesh_err)?,
        particles: node
            .publisher(keys::LOCALIZER_PARTICLES, Qos::Stream)
            .map_err(mesh_err)?,
        incidents: node
            .publisher(keys::INCIDENTS, Qos::Event)
            .map_err(mesh_err)?,
    };
    let (tx, rx) = flume::unbounded::<Event>();
    node.forward::<Pose2D, _, _>(keys::BASE_ODOM, &tx, Event::Odom)
        .map_err(mesh_err)?;
    node.forward::<RangeScan, _, _>(keys::SENSORS_RANGE, &tx, Event::Scan)
        .map_err(mesh_err)?;
    node.forward::<BeaconRanges, _, _>(keys::SENSORS_BEACONS, &tx, Event::Beacons)
        .map_err(mesh_err)?;
    node.forward::<Initialize, _, _>(keys::LOCALIZER_INITIALIZE, &tx, Event::Init)
        .map_err(mesh_err)?;
    {
        // Only a reload changes the map's own obstacles; local obstacles and
        // safety changes are not the localizer's business.
        let (tx, fetch_node, see_glass) = (tx.clone(), node.clone(), args.see_glass);
        node.subscribe_with::<MapChanged, _>(keys::MAP_CHANGED, move |m| {
            if m.reason == "reload" {
                fetch_map(&fetch_node, &tx, see_glass);
            }
        })
        .map_err(mesh_err)?;
    }
    let map = wait_for_map(&node, args.map_wait_s, args.see_glass)?;
    tracing::info!(
        polygons = map.geometry.polygons.len(),
        glass = map.glass,
        beacons = map.beacons.len(),
        "map loaded"
    );
    let filter = if args.method == "odometry" {
        Filter::Odometry(None)
    } else {
        let localizer =
            Localizer::new(&map.geometry, filter_params, args.seed).map_err(|e| e.to_string())?;
        Filter::Mcl(Box::new(localizer))
    };
    let service = Service {
        filter,
        map,
        initial,
        std_xy_m: args.initial_std_xy_m,
        std_yaw_rad: args.initial_std_yaw_rad,
        robot_radius_m: args.robot_radius_m,
        use_beacons: args.beacons,
        last_odom: None,
        mode: LocalizerMode::Unspecified,
        reason: "waiting for the first odometry".into(),
        figures: Figures::default(),
        beacons_used: 0,
        unknown_beacons: HashSet::new(),
        seq: 0,
    };
    let loop_node = node.clone();
    let periods = (
        Duration::from_secs_f64(args.particles_period_s),
        Duration::from_secs_f64(args.state_period_s),
        args.max_viewer_particles,
    );
    std::thread::Builder::new()
        .name("localizer".into())
        .spawn(move || event_loop(&loop_node, &rx, service, &ports, periods))
        .map_err(|e| format!("cannot start the localizer thread: {e}"))?;
    tracing::info!(method = args.method, "localizer ready");
    node.wait_for_shutdown().map_err(mesh_err)
}

fn ask_map(node: &Node) -> Result<ObstaclesReply, String> {
    node.query::<ObstaclesRequest, ObstaclesReply>(
        keys::MAP_OBSTACLES,
        &ObstaclesRequest {
            include_local: false,
        },
        Duration::from_secs(2),
    )
    .map_err(mesh_err)
}

fn fetch_map(node: &Arc<Node>, tx: &flume::Sender<Event>, see_glass: bool) {
    let (node, tx) = (node.clone(), tx.clone());
    let spawned = std::thread::Builder::new()
        .name("map".into())
        .spawn(move || {
            let map = ask_map(&node).and_then(|r| convert::sensed_map(&r, see_glass));
            let _ = tx.send(Event::Map(map));
        });
    if let Err(e) = spawned {
        tracing::warn!(error = %e, "cannot start a map query thread");
    }
}

fn wait_for_map(node: &Node, wait_s: f64, see_glass: bool) -> Result<SensedMap, String> {
    let start = Instant::now();
    loop {
        let error = match ask_map(node).and_then(|r| convert::sensed_map(&r, see_glass)) {
            Ok(map) => return Ok(map),
            Err(e) => e,
        };
        if start.elapsed().as_secs_f64() >= wait_s {
            return Err(format!(
                "no usable map from map/obstacles in {wait_s} s: {error}"
            ));
        }
        tracing::info!(%error, "waiting for the map service");
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// The modes are judged again this often between scans (wall time): a still
/// robot in a quiet world gets a scan only on change, and at 10x sim speed
/// 50 ms is half a second of sim time.
const TICK_PERIOD: Duration = Duration::from_millis(50);

fn event_loop(
    node: &Arc<Node>,
    rx: &flume::Receiver<Event>,
    mut service: Service,
    ports: &Ports,
    (particles_period, state_period, max_particles): (Duration, Duration, usize),
) {
    let clock = node.clock();
    let mut last_particles = Instant::now();
    let mut last_state = Instant::now();
    let mut published: Option<[u64; 4]> = None;
    let mut last_tick = Instant::now();
    loop {
        let event = match rx.recv_timeout(TICK_PERIOD) {
            Ok(event) => Some(event),
            Err(flume::RecvTimeoutError::Timeout) => None,
            Err(flume::RecvTimeoutError::Disconnected) => return,
        };
        let now = clock.now_s();
        if let Some(event) = event {
            service.handle(event, now, ports);
        }
        if last_tick.elapsed() >= TICK_PERIOD {
            last_tick = Instant::now();
            service.tick(now, ports);
        }
        if last_particles.elapsed() >= particles_period {
            last_particles = Instant::now();
            if let Filter::Mcl(localizer) = &service.filter {
                // Only when they moved: an idle robot's particles stand still.
                let mark = fingerprint(localizer.particles());
                if published != Some(mark) {
                    published = Some(mark);
                    put(
                        &ports.particles,
                        &convert::particles(localizer.particles(), max_particles, now),
                    );
                }
            }
        }
        if last_state.elapsed() >= state_period {
            last_state = Instant::now();
            service.publish_state(now, ports);
        }
    }
}

/// A cheap mark of the particle set: its size and its first and last poses.
fn fingerprint(particles: &[guia_localizer::Particle]) -> [u64; 4] {
    let first = particles.first().map(|p| p.pose);
    let last = particles.last().map(|p| p.pose);
    [
        particles.len() as u64,
        first.map_or(0, |p| p.x.to_bits() ^ p.yaw.to_bits()),
        first.map_or(0, |p| p.y.to_bits()),
        last.map_or(0, |p| p.x.to_bits() ^ p.y.to_bits()),
    ]
}

fn put<M: prost::Message + prost::Name>(publisher: &Publisher<M>, msg: &M) {
    if let Err(e) = publisher.put(msg) {
        tracing::warn!(key = publisher.key(), error = %e, "could not publish");
    }
}

impl Service {
    fn handle(&mut self, event: Event, now: f64, ports: &Ports) {
        let warn = |key: &str, e: String| {
            tracing::warn!(key, error = %e, "ignored an unusable message");
        };
        match event {
            Event::Odom(msg) => match convert::pose(&msg, convert::ODOM, "base/odom") {
                Ok(odom) => self.on_odom(odom, msg.stamp_s, now, ports),
                Err(e) => warn(keys::BASE_ODOM, e),
            },
            Event::Scan(msg) => match convert::scan(&msg, self.robot_radius_m) {
                Ok((odom, beams)) => {
                    if let Filter::Mcl(localizer) = &mut self.filter {
                        if self.last_odom.is_some() {
                            let report = localizer.update_ranges(odom, &beams, now);
                            tracing::debug!(
                                now,
                                score = report.match_score,
                                used = report.used_beams,
                                skipped = report.skipped_beams,
                                "scan"
                            );
                            self.after_update(report, now, ports);
                        }
                    }
                }
                Err(e) => warn(keys::SENSORS_RANGE, e),
            },
            Event::Beacons(msg) => self.on_beacons(&msg, now, ports),
            Event::Init(msg) => self.on_init(msg, now, ports),
            Event::Map(reply) => match reply {
                Ok(map) => {
                    if let Filter::Mcl(localizer) = &mut self.filter {
                        if let Err(e) = localizer.set_map(&map.geometry) {
                            self.incident(
                                ports,
                                "localizer_map",
                                format!("the reloaded map is unusable, keeping the old one: {e}"),
                                Severity::Error,
                                code::BAD_MAP,
                                now,
                            );
                            return;
                        }
                    }
                    tracing::info!(version = map.version, "map reloaded");
                    self.map = map;
                }
                Err(e) => tracing::warn!(error = %e, "map reload: keeping the old map"),
            },
        }
    }

    fn on_odom(&mut self, odom: Pose, stamp_s: f64, now: f64, ports: &Ports) {
        let stamp = if stamp_s > 0.0 { stamp_s } else { now };
        let first = self.last_odom.is_none();
        self.last_odom = Some(odom);
        // At power-up the odometry frame is where the robot was put: the
        // initial pose, or the map's own frame.
        let start = self.initial.unwrap_or(odom);
        let (estimate, mode) = match &mut self.filter {
            Filter::Mcl(localizer) => {
                if first {
                    localizer.init_pose(start, self.std_xy_m, self.std_yaw_rad);
                }
                localizer.predict(odom);
                let estimate = localizer.estimate();
                let mode = convert::mode(estimate.mode);
                (estimate, mode)
            }
            Filter::Odometry(map_from_odom) => {
                let t = *map_from_odom.get_or_insert_with(|| start.compose(&odom.inverse()));
                let estimate = guia_localizer::Estimate {
                    pose: t.compose(&odom),
                    covariance: [0.0; 9],
                    mode: Mode::Tracking,
                };
                (estimate, LocalizerMode::Odometry)
            }
        };
        if first {
            self.set_mode(
                mode,
                "started at the first odometry pose".into(),
                now,
                ports,
            );
        }
        put(
            &ports.pose,
            &convert::localized(&estimate, mode, &odom, stamp),
        );
    }

    fn on_beacons(&mut self, msg: &BeaconRanges, now: f64, ports: &Ports) {
        let filtering = matches!(self.filter, Filter::Mcl(_));
        if !self.use_beacons || !filtering || self.last_odom.is_none() {
            return;
        }
        let (odom, readings, unknown) = match convert::beacons(msg, &self.map.beacons) {
            Ok(parts) => parts,
            Err(e) => {
                tracing::warn!(key = keys::SENSORS_BEACONS, error = %e, "ignored an unusable message");
                return;
            }
        };
        for id in unknown {
            if self.unknown_beacons.insert(id.clone()) {
                self.incident(
                    ports,
                    "unknown_beacon",
                    format!("beacon {id:?} is not in the map: its ranges are ignored"),
                    Severity::Warning,
                    code::UNKNOWN_BEACON,
                    now,
                );
            }
        }
        self.beacons_used = readings.len() as u32;
        if let (Filter::Mcl(localizer), false) = (&mut self.filter, readings.is_empty()) {
            // Its mode change counts; its figures are not the ring's.
            let report = localizer.update_beacons(odom, &readings, now);
            if let Some((mode, reason)) = report.mode_changed {
                self.set_mode(convert::mode(mode), reason, now, ports);
            }
        }
    }

    fn on_init(&mut self, msg: Initialize, now: f64, ports: &Ports) {
        let source = if msg.source.is_empty() {
            "someone".to_string()
        } else {
            msg.source.clone()
        };
        let std_xy = if msg.std_xy_m > 0.0 {
            msg.std_xy_m
        } else {
            self.std_xy_m
        };
        let std_yaw = if msg.std_yaw_rad > 0.0 {
            msg.std_yaw_rad
        } else {
            self.std_yaw_rad
        };
        match (msg.how, &mut self.filter) {
            (Some(How::Pose(p)), filter) => {
                match convert::pose(&p, convert::MAP, "Initialize.pose") {
                    Ok(pose) => {
                        match filter {
                            Filter::Mcl(localizer) => localizer.init_pose(pose, std_xy, std_yaw),
                            Filter::Odometry(t) => match self.last_odom {
                                Some(odom) => *t = Some(pose.compose(&odom.inverse())),
                                None => self.initial = Some(pose),
                            },
                        }
                        let mode = match &self.filter {
                            Filter::Mcl(l) => convert::mode(l.mode()),
                            Filter::Odometry(_) => LocalizerMode::Odometry,
                        };
                        let reason = format!(
                            "pose set by {source} at ({:.2}, {:.2}, {:.2})",
                            pose.x, pose.y, pose.yaw
                        );
                        self.incident(ports, "pose_set", reason.clone(), Severity::Info, 0, now);
                        self.set_mode(mode, reason, now, ports);
                    }
                    Err(e) => self.refuse(ports, format!("initialize from {source}: {e}"), now),
                }
            }
            (Some(How::Global(true)), Filter::Mcl(localizer)) => {
                let reason = format!("global localization asked by {source}");
                localizer.init_global(&reason);
                let mode = convert::mode(localizer.mode());
                self.set_mode(mode, reason, now, ports);
            }
            (Some(How::Global(true)), Filter::Odometry(_)) => self.refuse(
                ports,
                format!(
                    "global localization asked by {source}: the localizer runs --method odometry"
                ),
                now,
            ),
            _ => self.refuse(
                ports,
                format!("initialize from {source} has neither a pose nor global = true"),
                now,
            ),
        }
    }

    fn tick(&mut self, now: f64, ports: &Ports) {
        if let Filter::Mcl(localizer) = &mut self.filter {
            if let Some((mode, reason)) = localizer.tick(now) {
                self.set_mode(convert::mode(mode), reason, now, ports);
            }
        }
    }

    fn after_update(&mut self, report: UpdateReport, now: f64, ports: &Ports) {
        self.figures = Figures {
            match_score: report.match_score,
            used_beams: report.used_beams,
            skipped_beams: report.skipped_beams,
        };
        if let Some((mode, reason)) = report.mode_changed {
            self.set_mode(convert::mode(mode), reason, now, ports);
        }
    }

    fn set_mode(&mut self, mode: LocalizerMode, reason: String, now: f64, ports: &Ports) {
        if mode == self.mode && reason == self.reason {
            return;
        }
        let changed = mode != self.mode;
        let before = std::mem::replace(&mut self.mode, mode);
        self.reason = reason;
        if changed {
            tracing::info!(from = ?before, to = ?mode, reason = self.reason, "localizer mode");
            let (kind, severity, code) = match mode {
                LocalizerMode::Lost => ("localization_lost", Severity::Error, code::LOST),
                LocalizerMode::Relocalizing => {
                    ("relocalizing", Severity::Warning, code::RELOCALIZING)
                }
                _ => ("localized", Severity::Info, 0),
            };
            // The first mode at start is not news; every later change is.
            if before != LocalizerMode::Unspecified || code != 0 {
                let detail = self.reason.clone();
                self.incident(ports, kind, detail, severity, code, now);
            }
        }
        self.publish_state(now, ports);
    }

    fn publish_state(&mut self, now: f64, ports: &Ports) {
        self.seq += 1;
        let particles = match &self.filter {
            Filter::Mcl(l) => l.particles().len() as u32,
            Filter::Odometry(_) => 0,
        };
        put(
            &ports.state,
            &LocalizerState {
                mode: self.mode as i32,
                reason: self.reason.clone(),
                particles,
                r#match: self.figures.match_score,
                skipped_beams: self.figures.skipped_beams,
                used_beams: self.figures.used_beams,
                beacons: self.beacons_used,
                stamp_s: now,
                seq: self.seq,
            },
        );
    }

    fn refuse(&mut self, ports: &Ports, detail: String, now: f64) {
        tracing::warn!("{detail}");
        self.incident(
            ports,
            "localizer_refused",
            detail,
            Severity::Warning,
            code::REFUSED,
            now,
        );
    }

    fn incident(
        &mut self,
        ports: &Ports,
        kind: &str,
        detail: String,
        severity: Severity,
        code: u32,
        now: f64,
    ) {
        let estimate = match &self.filter {
            Filter::Mcl(l) => Some(l.estimate().pose),
            Filter::Odometry(_) => None,
        };
        put(
            &ports.incidents,
            &Incident {
                kind: kind.into(),
                error: (code != 0).then(|| common::Error {
                    code,
                    reason: detail.clone(),
                }),
                detail,
                source: "localizer".into(),
                stamp_s: now,
                r#where: estimate.map(|p| common::Point2 { x_m: p.x, y_m: p.y }),
                severity: severity as i32,
                seq: self.seq,
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{CommandFactory, Parser};

    #[test]
    fn the_flags_are_consistent_and_parse_a_manifest_line() {
        Args::command().debug_assert();
        let args = Args::try_parse_from([
            "guia-localizer",
            "--method=odometry",
            "--initial-pose=-1.5,2,0.3",
            "--beacons=false",
            "--param=max_particles=3000,lost_after_s=4",
        ])
        .unwrap();
        assert_eq!(args.method, "odometry");
        assert!(!args.beacons && args.params.len() == 2);
        assert_eq!(parse_pose("-1.5,2,0.3").unwrap(), Pose::new(-1.5, 2.0, 0.3));
        assert!(parse_pose("1,2").unwrap_err().contains("X,Y,YAW"));
    }
}
