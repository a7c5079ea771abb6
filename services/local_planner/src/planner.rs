//! The local planner's state machine (the seed's 4.3.5.6): follow the path
//! in batches of setpoints, recheck the overlap, dodge with grid A*, and on
//! a blockage reduce the local safety, retry, ask the global planner and
//! finally report blocked. Inputs are plain method calls, outputs a list of
//! [`Output`]s the adapter turns into messages; nothing here knows Zenoh.

use crate::config::Params;
use crate::geometry::{distance_to_polyline, split_segment, toward, Point};
use crate::local_grid::{Disc, LocalGrid, StaticWindow};
use crate::search::{GridSearch, Limits, Status as SearchStatus};
use std::collections::VecDeque;

/// How long the first batch waits for the map service's window.
const WINDOW_WAIT_S: f64 = 0.5;

/// Error codes of the local planner (300-399).
pub mod code {
    /// A sensed obstacle is inside the robot zone: stopped.
    pub const OBSTACLE_IN_ROBOT_ZONE: u32 = 301;
    /// Preempted by the brain: stopped and cleared.
    pub const PREEMPTED: u32 = 302;
    /// No local way round and the global replan failed.
    pub const BLOCKED: u32 = 310;
    /// Too far from the global path and the global replan failed.
    pub const DEVIATION: u32 = 311;
    /// The goal message was unusable.
    pub const INVALID_GOAL: u32 = 320;
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Idle,
    Following,
    Dodging,
    Replanning,
    Arrived,
    Blocked,
    Stopped,
}

/// What the brain asks for: a global path to follow, or only a goal.
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    pub id: u64,
    /// Global path (start, vertices, goal); empty for free navigation.
    pub waypoints: Vec<Point>,
    pub goal: Point,
    /// False: blind splitter, sensors ignored.
    pub use_sensors: bool,
    /// None: the configured goal margin.
    pub goal_margin_m: Option<f64>,
}

/// One setpoint and the max speed on the stretch that ends at it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    pub point: Point,
    pub max_speed_m_s: f64,
}

/// What the planner reports on every state change.
#[derive(Clone, Debug, PartialEq)]
pub struct StatusReport {
    pub goal_id: u64,
    pub state: State,
    pub detail: String,
    pub at: Point,
    pub deviation_m: f64,
    pub max_speed_m_s: f64,
    pub local_replans: u32,
    pub global_replans: u32,
    pub safety_reductions: u32,
    pub stamp_s: f64,
    /// 0, or a code of [`code`].
    pub error_code: u32,
}

/// A change the planner asks of the map service's local safety distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SafetyChange {
    Reduce { percent: u32 },
    Restore,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    Setpoints {
        batch_id: u64,
        setpoints: Vec<Setpoint>,
        replace: bool,
    },
    Stop {
        reason: String,
    },
    Status(StatusReport),
    /// The local path (red in the viewer).
    LocalPath(Vec<Point>),
    /// The part followed so far (blue).
    Followed(Vec<Point>),
    /// Sensed obstacles inside the sensor range, for the map service.
    KeepObstacles(Vec<Disc>),
    /// Ask the global planner for a new path (answer with `on_plan_reply`).
    RequestPlan {
        request_id: u64,
        start: Point,
        goal: Point,
        extra: Vec<Disc>,
    },
    /// Ask the map service for a window of its grid (answer with `on_window`).
    RequestWindow {
        center: Point,
        half_size_m: f64,
    },
    Safety(SafetyChange),
}

/// The global planner's answer to a `RequestPlan`.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanReply {
    Path(Vec<Point>),
    Failed(String),
}

#[derive(Clone, Copy, Debug)]
struct RefPoint {
    p: Point,
    /// Index in the route of the global waypoint this vertex is.
    route_index: Option<usize>,
}

#[derive(Clone, Copy, Debug)]
struct Pending {
    batch_id: u64,
    index: u32,
    point: Point,
    /// On the way round an obstacle (not yet back on the global path).
    dodge: bool,
}

struct Active {
    route: Vec<Point>,
    has_global_path: bool,
    goal: Point,
    use_sensors: bool,
    margin_m: f64,
    /// Still to split; `reference[0]` is where the last batch ended.
    reference: Vec<RefPoint>,
    route_next: usize,
    pending: VecDeque<Pending>,
    replace_next: bool,
    block_attempts: u32,
    awaiting_plan: Option<(u64, f64, &'static str)>,
    followed: Vec<Point>,
}

/// The local planner. One per process; not thread-safe by itself (the
/// adapter feeds it from one loop).
pub struct Planner {
    params: Params,
    active: Option<Active>,
    state: State,
    last_detail: String,
    goal_id: u64,
    robot: Option<Point>,
    discs: Vec<Disc>,
    window: Option<StaticWindow>,
    window_requested: Option<(Point, f64)>,
    window_stale: bool,
    /// When the first window was asked for (none has arrived yet).
    window_wait_from: Option<f64>,
    grid_inputs_changed: bool,
    /// The map window changed since the grid was built.
    static_changed: bool,
    grid_center: Option<Point>,
    local_safety_m: f64,
    min_safety_m: f64,
    grid: Option<LocalGrid>,
    search: GridSearch,
    next_batch_id: u64,
    next_request_id: u64,
    local_replans: u32,
    global_replans: u32,
    safety_reductions: u32,
    last_speed_m_s: f64,
}

impl Planner {
    pub fn new(params: Params) -> Self {
        Self {
            local_safety_m: params.safety_m,
            min_safety_m: params.min_safety_m,
            params,
            active: None,
            state: State::Idle,
            last_detail: String::new(),
            goal_id: 0,
            robot: None,
            discs: Vec::new(),
            window: None,
            window_requested: None,
            window_stale: false,
            window_wait_from: None,
            grid_inputs_changed: true,
            static_changed: true,
            grid_center: None,
            grid: None,
            search: GridSearch::new(),
            next_batch_id: 1,
            next_request_id: 1,
            local_replans: 0,
            global_replans: 0,
            safety_reductions: 0,
            last_speed_m_s: 0.0,
        }
    }

    pub fn state(&self) -> State {
        self.state
    }
    pub fn params(&self) -> &Params {
        &self.params
    }
    /// The grid of the last cycle (for the viewer).
    pub fn grid(&self) -> Option<&LocalGrid> {
        self.grid.as_ref()
    }
    pub fn local_safety_m(&self) -> f64 {
        self.local_safety_m
    }

    /// A new goal replaces whatever was running.
    pub fn set_goal(&mut self, goal: Goal, now_s: f64) -> Vec<Output> {
        let mut out = Vec::new();
        let bad = |what: &str| format!("goal {} rejected: {what}", goal.id);
        let problem = if !goal.goal.is_finite() || goal.waypoints.iter().any(|p| !p.is_finite()) {
            Some(bad("a coordinate is not a finite number"))
        } else if goal
            .goal_margin_m
            .is_some_and(|m| !(m.is_finite() && m > 0.0))
        {
            Some(bad("goal_margin_m must be positive"))
        } else {
            None
        };
        self.goal_id = goal.id;
        self.local_replans = 0;
        self.global_replans = 0;
        if self.safety_reductions > 0 {
            self.safety_reductions = 0;
            self.local_safety_m = self.params.safety_m;
            out.push(Output::Safety(SafetyChange::Restore));
        }
        if let Some(reason) = problem {
            self.active = None;
            self.set_state(State::Stopped, reason, code::INVALID_GOAL, now_s, &mut out);
            return out;
        }
        let has_global_path = !goal.waypoints.is_empty();
        let route = if has_global_path {
            goal.waypoints.clone()
        } else {
            vec![goal.goal]
        };
        let target = if has_global_path {
            *route.last().unwrap_or(&goal.goal)
        } else {
            goal.goal
        };
        self.active = Some(Active {
            route,
            has_global_path,
            goal: target,
            use_sensors: goal.use_sensors,
            margin_m: goal.goal_margin_m.unwrap_or(self.params.goal_margin_m),
            reference: Vec::new(),
            route_next: 0,
            pending: VecDeque::new(),
            replace_next: true,
            block_attempts: 0,
            awaiting_plan: None,
            followed: Vec::new(),
        });
        self.window_requested = None;
        self.set_state(
            State::Following,
            format!("goal {} received", goal.id),
            0,
            now_s,
            &mut out,
        );
        if self.robot.is_some() {
            self.start_reference();
            self.process(now_s, &mut out);
        }
        out
    }

    /// A goal message that did not convert: stop whatever ran and say why.
    pub fn reject_goal(&mut self, goal_id: u64, reason: &str, now_s: f64) -> Vec<Output> {
        let mut out = vec![Output::Stop {
            reason: format!("goal {goal_id} rejected"),
        }];
        self.goal_id = goal_id;
        self.active = None;
        let detail = format!("goal {goal_id} rejected: {reason}");
        self.set_state(State::Stopped, detail, code::INVALID_GOAL, now_s, &mut out);
        out
    }

    /// The map service did not answer `map/grid`: plan on the sensed
    /// obstacles alone (local-only navigation) rather than wait.
    pub fn window_unavailable(&mut self, now_s: f64) -> Vec<Output> {
        self.window_wait_from = None;
        let mut out = Vec::new();
        self.process(now_s, &mut out);
        out
    }

    /// The map changed: fetch the window again (at most once a second).
    pub fn map_changed(&mut self) {
        self.window_stale = true;
    }

    /// The brain's interrupt: stop, clear, wait for a new goal.
    pub fn on_preempt(&mut self, reason: &str, now_s: f64) -> Vec<Output> {
        let mut out = vec![Output::Stop {
            reason: format!("preempted: {reason}"),
        }];
        self.active = None;
        self.set_state(
            State::Stopped,
            format!("preempted: {reason}"),
            code::PREEMPTED,
            now_s,
            &mut out,
        );
        out
    }

    pub fn on_pose(&mut self, robot: Point, now_s: f64) -> Vec<Output> {
        let mut out = Vec::new();
        if !robot.is_finite() {
            return out;
        }
        let first = self.robot.is_none();
        self.robot = Some(robot);
        if let Some(a) = self.active.as_mut() {
            if first && a.reference.is_empty() {
                self.start_reference();
            }
        }
        if let Some(a) = self.active.as_mut() {
            if a.followed
                .last()
                .is_none_or(|last| last.distance(robot) >= 0.05)
            {
                a.followed.push(robot);
                out.push(Output::Followed(a.followed.clone()));
            }
            while a
                .pending
                .front()
                .is_some_and(|p| p.point.distance(robot) <= self.params.overlap_margin_m)
            {
                a.pending.pop_front();
            }
        }
        self.process(now_s, &mut out);
        out
    }

    /// Sensed obstacles: those within sensor range are kept (all of them,
    /// the robot may reverse), the others ignored.
    pub fn on_obstacles(&mut self, discs: &[Disc], now_s: f64) -> Vec<Output> {
        let mut out = Vec::new();
        let Some(robot) = self.robot else {
            return out;
        };
        let range = self.params.sensor_radius_m;
        self.discs = discs
            .iter()
            .filter(|d| d.center.is_finite() && d.radius_m.is_finite() && d.radius_m >= 0.0)
            .filter(|d| d.center.distance(robot) - d.radius_m <= range)
            .copied()
            .collect();
        self.grid_inputs_changed = true;
        self.process(now_s, &mut out);
        // After the reaction: a stop or a dodge goes out first.
        if !self.discs.is_empty() {
            out.push(Output::KeepObstacles(self.discs.clone()));
        }
        out
    }

    /// Where the base is on its queue.
    pub fn on_progress(
        &mut self,
        batch_id: u64,
        next_index: u32,
        idle: bool,
        now_s: f64,
    ) -> Vec<Output> {
        let mut out = Vec::new();
        if let Some(a) = self.active.as_mut() {
            while a.pending.front().is_some_and(|p| {
                p.batch_id < batch_id || (p.batch_id == batch_id && p.index < next_index)
            }) {
                a.pending.pop_front();
            }
            // An idle report older than the newest batch sent is stale (it
            // crossed that batch on the way): the base is not done with it.
            if idle && a.pending.back().is_none_or(|p| batch_id >= p.batch_id) {
                a.pending.clear();
            }
        }
        self.process(now_s, &mut out);
        out
    }

    /// The map service's window around the robot.
    pub fn on_window(&mut self, window: StaticWindow, now_s: f64) -> Vec<Output> {
        self.window = Some(window);
        self.static_changed = true;
        let mut out = Vec::new();
        self.process(now_s, &mut out);
        out
    }

    /// The map service's local safety distance changed (or answered).
    pub fn on_safety(&mut self, local_safety_m: f64, min_safety_m: f64) {
        if local_safety_m.is_finite() && local_safety_m >= 0.0 {
            self.local_safety_m = local_safety_m;
        }
        if min_safety_m.is_finite() && min_safety_m >= 0.0 {
            self.min_safety_m = min_safety_m.max(self.params.min_safety_m);
        }
    }

    /// Drives retries and timeouts when nothing else arrives.
    pub fn tick(&mut self, now_s: f64) -> Vec<Output> {
        let mut out = Vec::new();
        self.process(now_s, &mut out);
        out
    }

    pub fn on_plan_reply(&mut self, request_id: u64, reply: PlanReply, now_s: f64) -> Vec<Output> {
        let mut out = Vec::new();
        let Some(a) = self.active.as_mut() else {
            return out;
        };
        let Some((waiting, _, why)) = a.awaiting_plan else {
            return out;
        };
        if waiting != request_id {
            return out;
        }
        a.awaiting_plan = None;
        match reply {
            PlanReply::Path(points)
                if points.len() >= 2 && points.iter().all(|p| p.is_finite()) =>
            {
                self.global_replans += 1;
                a.goal = points[points.len() - 1];
                a.route = points;
                a.has_global_path = true;
                a.block_attempts = 0;
                a.replace_next = true;
                self.start_reference();
                let detail = format!("following the global replan ({why})");
                self.set_state(State::Following, detail, 0, now_s, &mut out);
                self.process(now_s, &mut out);
            }
            PlanReply::Path(_) => self.blocked(
                why,
                "the global planner returned an empty path",
                now_s,
                &mut out,
            ),
            PlanReply::Failed(reason) => self.blocked(why, &reason, now_s, &mut out),
        }
        out
    }

    fn blocked(&mut self, why: &str, reason: &str, now_s: f64, out: &mut Vec<Output>) {
        let code = if why == "deviation" {
            code::DEVIATION
        } else {
            code::BLOCKED
        };
        let detail = format!("blocked: {why}; global replan failed: {reason}");
        self.active = None;
        out.push(Output::Stop {
            reason: detail.clone(),
        });
        self.set_state(State::Blocked, detail, code, now_s, out);
    }

    fn set_state(
        &mut self,
        state: State,
        detail: String,
        error_code: u32,
        now_s: f64,
        out: &mut Vec<Output>,
    ) {
        if state == self.state && detail == self.last_detail {
            return;
        }
        self.state = state;
        self.last_detail = detail.clone();
        let at = self.robot.unwrap_or_default();
        let deviation_m = self
            .active
            .as_ref()
            .filter(|a| a.has_global_path)
            .map_or(0.0, |a| distance_to_polyline(at, &a.route));
        out.push(Output::Status(StatusReport {
            goal_id: self.goal_id,
            state,
            detail,
            at,
            deviation_m,
            max_speed_m_s: self.last_speed_m_s,
            local_replans: self.local_replans,
            global_replans: self.global_replans,
            safety_reductions: self.safety_reductions,
            stamp_s: now_s,
            error_code,
        }));
    }

    /// Reference = robot, then the route from the first waypoint that is not
    /// already within `min_goal_distance_m` of it.
    fn start_reference(&mut self) {
        let (Some(robot), Some(a)) = (self.robot, self.active.as_mut()) else {
            return;
        };
        let last = a.route.len() - 1;
        let first = (0..=last)
            .find(|&i| a.route[i].distance(robot) > self.params.min_goal_distance_m)
            .unwrap_or(last);
        a.route_next = first;
        a.reference = std::iter::once(RefPoint {
            p: robot,
            route_index: None,
        })
        .chain((first..=last).map(|i| RefPoint {
            p: a.route[i],
            route_index: Some(i),
        }))
        .collect();
        a.pending.clear();
        a.replace_next = true;
    }

    /// Restart splitting from the robot through what the base had queued
    /// (after a stop, the base's queue is gone).
    fn restart_from_robot(&mut self, robot: Point) {
        if let Some(a) = self.active.as_mut() {
            let mut reference = vec![RefPoint {
                p: robot,
                route_index: None,
            }];
            reference.extend(a.pending.iter().map(|p| RefPoint {
                p: p.point,
                route_index: None,
            }));
            reference.extend(a.reference.iter().skip(1).copied());
            a.reference = reference;
            a.pending.clear();
            a.replace_next = true;
        }
    }

    fn process(&mut self, now_s: f64, out: &mut Vec<Output>) {
        let Some(robot) = self.robot else {
            return;
        };
        let Some(a) = self.active.as_ref() else {
            return;
        };
        if a.reference.is_empty() {
            return;
        }
        if robot.distance(a.goal) <= a.margin_m {
            let detail = format!("arrived at ({:.2}, {:.2})", a.goal.x, a.goal.y);
            self.active = None;
            self.set_state(State::Arrived, detail, 0, now_s, out);
            return;
        }
        let use_sensors = a.use_sensors;
        if let Some((_, asked_s, why)) = a.awaiting_plan {
            if now_s - asked_s > self.params.plan_timeout_s {
                let reason = format!("no answer in {} s", self.params.plan_timeout_s);
                self.blocked(why, &reason, now_s, out);
            }
            return;
        }
        if use_sensors {
            self.maybe_request_window(robot, now_s, out);
            self.rebuild_grid(robot);
            if let Some(d) = self
                .discs
                .iter()
                .find(|d| d.center.distance(robot) < d.radius_m + self.params.robot_radius_m)
            {
                if self.state != State::Stopped {
                    out.push(Output::Stop {
                        reason: "obstacle inside the robot zone".into(),
                    });
                    if let Some(a) = self.active.as_mut() {
                        a.pending.clear();
                    }
                }
                let detail = format!(
                    "obstacle at ({:.2}, {:.2}) r {:.2} m inside the robot zone",
                    d.center.x, d.center.y, d.radius_m
                );
                self.set_state(
                    State::Stopped,
                    detail,
                    code::OBSTACLE_IN_ROBOT_ZONE,
                    now_s,
                    out,
                );
                return;
            }
            if self.state == State::Stopped {
                self.restart_from_robot(robot);
                self.set_state(
                    State::Following,
                    "robot zone clear, resuming".into(),
                    0,
                    now_s,
                    out,
                );
            }
        } else {
            self.grid = None;
        }
        let Some(a) = self.active.as_ref() else {
            return;
        };
        if a.has_global_path && self.state != State::Replanning {
            let deviation = distance_to_polyline(robot, &a.route);
            if deviation > self.params.max_deviation_m {
                let why = format!("{deviation:.2} m from the global path");
                self.request_plan(robot, "deviation", why, now_s, out);
                return;
            }
        }
        if use_sensors {
            if let Some(hit) = self.first_blocked_ahead(robot) {
                self.dodge(robot, hit, now_s, out);
                return;
            }
            if self.state == State::Replanning {
                if let Some(a) = self.active.as_mut() {
                    a.block_attempts = 0;
                }
                self.set_state(State::Following, "the way cleared".into(), 0, now_s, out);
            }
        }
        // Before the first map window, what lies ahead is unknown: wait for it
        // a little rather than send setpoints that may go into a wall.
        let waiting = self.window.is_none()
            && self
                .window_wait_from
                .is_some_and(|t| now_s - t < WINDOW_WAIT_S);
        if !waiting {
            self.maybe_send_batch(robot, now_s, out);
        }
        self.check_dodge_done(now_s, out);
    }

    fn maybe_request_window(&mut self, robot: Point, now_s: f64, out: &mut Vec<Output>) {
        let half =
            self.params.search_radius_m + self.params.robot_radius_m + self.params.safety_m + 1.0;
        // The window reaches 1 m past the search radius: refetch after 0.5 m
        // of travel, or when the map changed (at most once a second).
        let stale = self.window_requested.is_none_or(|(c, at_s)| {
            c.distance(robot) > 0.5 || (self.window_stale && now_s - at_s >= 1.0)
        });
        if stale {
            self.window_requested = Some((robot, now_s));
            self.window_stale = false;
            if self.window.is_none() && self.window_wait_from.is_none() {
                self.window_wait_from = Some(now_s);
            }
            out.push(Output::RequestWindow {
                center: robot,
                half_size_m: half,
            });
        }
    }

    /// Rebuilds the whole grid when the map window changed or the robot
    /// moved 10 cm from where it was built; otherwise only the sensed discs
    /// and the band are refreshed (the cheap part, every cycle).
    fn rebuild_grid(&mut self, robot: Point) {
        let p = &self.params;
        let inflation = p.robot_radius_m + self.local_safety_m;
        let near = self.grid_center.is_some_and(|c| c.distance(robot) < 0.1);
        match self.grid.as_mut() {
            Some(grid) if near && !self.static_changed => {
                if self.grid_inputs_changed || grid.inflation_m() != inflation {
                    grid.update_local(&self.discs, inflation);
                }
            }
            _ => {
                self.grid_center = Some(robot);
                self.static_changed = false;
                self.grid = Some(LocalGrid::build(
                    robot,
                    p.search_radius_m,
                    p.cell_m,
                    inflation,
                    self.window.as_ref(),
                    &self.discs,
                    p.slow_clearance_m,
                ));
            }
        }
        self.grid_inputs_changed = false;
    }

    /// A point is blocked when it is deeper than `slack_m` in the safety
    /// band and nearer the obstacle than the robot is now (a robot already
    /// inside the band may still move away).
    fn blocked_at(grid: &LocalGrid, p: Point, robot_clearance: f64, slack_m: f64) -> bool {
        let d = grid.obstacle_distance(p);
        d < grid.inflation_m() - slack_m && d < robot_clearance - 1e-3
    }

    /// Paths are planned with the whole band but only given up when an
    /// obstacle comes this much deeper into it: without this hysteresis a
    /// path along the band's edge would be replanned at every cycle.
    fn slack_m(grid: &LocalGrid) -> f64 {
        (2.5 * grid.cell_m()).max(0.05)
    }

    fn segment_blocked(
        grid: &LocalGrid,
        a: Point,
        b: Point,
        robot_clearance: f64,
        slack_m: f64,
    ) -> Option<Point> {
        let steps = (a.distance(b) / (grid.cell_m() * 0.5)).ceil().max(1.0) as usize;
        (0..=steps)
            .map(|k| a.lerp(b, k as f64 / steps as f64))
            .find(|&p| Self::blocked_at(grid, p, robot_clearance, slack_m))
    }

    /// The first blocked point on what the robot will drive: the queued
    /// setpoints, then the next stretch within sensor range (including the
    /// overlap, so it reacts before it gets there).
    fn first_blocked_ahead(&self, robot: Point) -> Option<Point> {
        let (grid, a) = (self.grid.as_ref()?, self.active.as_ref()?);
        let clearance = grid.obstacle_distance(robot);
        let slack = Self::slack_m(grid);
        let mut from = robot;
        let ahead = self.preview(robot, a).into_iter().map(|(p, _, _)| p);
        for p in a.pending.iter().map(|p| p.point).chain(ahead) {
            if let Some(hit) = Self::segment_blocked(grid, from, p, clearance, slack) {
                return Some(hit);
            }
            from = p;
        }
        None
    }

    /// The next points split from the reference that are within sensor
    /// range: each with the reference segment it lies on and whether it is
    /// that segment's end vertex.
    fn preview(&self, robot: Point, a: &Active) -> Vec<(Point, usize, bool)> {
        let mut points = Vec::new();
        for (j, w) in a.reference.windows(2).enumerate() {
            let split = split_segment(w[0].p, w[1].p, self.params.point_spacing_m);
            let n = split.len();
            for (k, p) in split.into_iter().enumerate() {
                if p.distance(robot) > self.params.sensor_radius_m {
                    return points;
                }
                points.push((p, j, k + 1 == n));
            }
        }
        points
    }

    fn speed_at(&self, p: Point) -> f64 {
        let p_ = &self.params;
        let Some(grid) = self.grid.as_ref() else {
            return p_.max_speed_m_s;
        };
        let clearance = grid.obstacle_distance(p) - grid.inflation_m();
        let t = (clearance / p_.slow_clearance_m).clamp(0.0, 1.0);
        p_.min_speed_m_s + (p_.max_speed_m_s - p_.min_speed_m_s) * t
    }

    fn remaining_m(robot: Point, a: &Active) -> f64 {
        let mut from = robot;
        let mut total = 0.0;
        for p in &a.pending {
            total += from.distance(p.point);
            from = p.point;
        }
        total
    }

    /// Sends the next batch when the robot is in the overlap of the last one
    /// (the seed's "RobotEnSolapado") or has nothing queued.
    fn maybe_send_batch(&mut self, robot: Point, now_s: f64, out: &mut Vec<Output>) {
        let Some(a) = self.active.as_ref() else {
            return;
        };
        let trigger = self.params.overlap_diff_m + self.params.overlap_margin_m;
        if !a.pending.is_empty() && Self::remaining_m(robot, a) > trigger {
            return;
        }
        let preview = self.preview(robot, a);
        let Some(&(last, last_segment, last_is_end)) = preview.last() else {
            return;
        };
        // Hold back the points within `overlap_diff_m` of the end of the
        // range (checked now, rechecked with the next batch), unless the
        // range reaches the end of the reference: nothing comes after it.
        let reaches_end = last_is_end && last_segment + 2 == a.reference.len();
        let mut keep = preview.len();
        if !reaches_end {
            let mut along = 0.0;
            let mut prev = last;
            keep = 0;
            for (i, &(p, _, _)) in preview.iter().enumerate().rev() {
                along += prev.distance(p);
                prev = p;
                if along >= self.params.overlap_diff_m - 1e-9 && i + 1 < preview.len() {
                    keep = i + 1;
                    break;
                }
            }
            if keep == 0 && a.pending.is_empty() {
                keep = 1; // never leave the base with nothing to do
            }
        }
        keep = keep.min(self.params.setpoint_list_size);
        if keep == 0 {
            return;
        }
        let chosen = &preview[..keep];
        let setpoints: Vec<Setpoint> = chosen
            .iter()
            .map(|&(p, _, _)| Setpoint {
                point: p,
                max_speed_m_s: self.speed_at(p),
            })
            .collect();
        self.last_speed_m_s = setpoints
            .iter()
            .map(|s| s.max_speed_m_s)
            .fold(f64::INFINITY, f64::min);
        let batch_id = self.next_batch_id;
        self.next_batch_id += 1;
        let Some(a) = self.active.as_mut() else {
            return;
        };
        let replace = a.replace_next;
        a.replace_next = false;
        if replace {
            a.pending.clear();
        }
        for (i, (s, &(_, segment, _))) in setpoints.iter().zip(chosen).enumerate() {
            a.pending.push_back(Pending {
                batch_id,
                index: i as u32,
                point: s.point,
                dodge: a.reference[segment + 1].route_index.is_none(),
            });
        }
        // The reference now starts at the last point sent.
        let (cursor, segment, is_end) = chosen[keep - 1];
        let first_kept = segment + if is_end { 2 } else { 1 };
        for vertex in &a.reference[1..first_kept] {
            if let Some(ri) = vertex.route_index {
                a.route_next = (ri + 1).min(a.route.len() - 1);
            }
        }
        let mut reference = vec![RefPoint {
            p: cursor,
            route_index: None,
        }];
        reference.extend(a.reference.iter().skip(first_kept).copied());
        a.reference = reference;
        out.push(Output::Setpoints {
            batch_id,
            setpoints,
            replace,
        });
        let _ = now_s;
    }

    /// Back to FOLLOWING once the robot has passed the last point of the way
    /// round and only the global path is left.
    fn check_dodge_done(&mut self, now_s: f64, out: &mut Vec<Output>) {
        let done = self.active.as_ref().is_some_and(|a| {
            a.pending.iter().all(|p| !p.dodge)
                && a.reference.iter().skip(1).all(|r| r.route_index.is_some())
        });
        if self.state == State::Dodging && done {
            self.set_state(
                State::Following,
                "dodge done, back on the path".into(),
                0,
                now_s,
                out,
            );
        }
    }

    fn request_plan(
        &mut self,
        robot: Point,
        why: &'static str,
        detail: String,
        now_s: f64,
        out: &mut Vec<Output>,
    ) {
        let request_id = self.next_request_id;
        self.next_request_id += 1;
        let Some(a) = self.active.as_mut() else {
            return;
        };
        a.awaiting_plan = Some((request_id, now_s, why));
        a.pending.clear();
        let goal = a.goal;
        out.push(Output::Stop {
            reason: format!("replanning: {detail}"),
        });
        out.push(Output::RequestPlan {
            request_id,
            start: robot,
            goal,
            extra: self.discs.clone(),
        });
        self.set_state(
            State::Replanning,
            format!("asking the global planner: {detail}"),
            0,
            now_s,
            out,
        );
    }

    /// The dodge target: the next global waypoint if within sensor range,
    /// else where the robot-to-waypoint line crosses the search radius;
    /// moved along the reference when it falls in an obstacle.
    fn dodge_target(&self, robot: Point, grid: &LocalGrid, a: &Active) -> (Point, bool) {
        let wp = a.route[a.route_next.min(a.route.len() - 1)];
        let reach = self.params.search_radius_m - 2.0 * self.params.cell_m;
        let target = if robot.distance(wp) <= self.params.sensor_radius_m {
            wp
        } else {
            toward(robot, wp, reach)
        };
        if !grid.is_blocked(target)
            && target.distance(robot) >= self.params.min_goal_distance_m.min(robot.distance(wp))
        {
            return (target, target == wp);
        }
        // Farthest free point of the reference that is still within reach.
        let mut best = None;
        for w in a.reference.windows(2) {
            for p in split_segment(w[0].p, w[1].p, grid.cell_m()) {
                if p.distance(robot) > reach {
                    return best.map_or((target, false), |p| (p, false));
                }
                if !grid.is_blocked(p) {
                    best = Some(p);
                }
            }
        }
        best.map_or((target, target == wp), |p| (p, p == wp))
    }

    fn dodge(&mut self, robot: Point, hit: Point, now_s: f64, out: &mut Vec<Output>) {
        let (Some(grid), Some(a)) = (self.grid.as_ref(), self.active.as_ref()) else {
            return;
        };
        let (target, target_is_wp) = self.dodge_target(robot, grid, a);
        let path = Self::search_path(&mut self.search, grid, robot, target);
        match path {
            Some(path) => {
                self.local_replans += 1;
                let deviation = path
                    .iter()
                    .map(|p| distance_to_polyline(*p, &a.route))
                    .fold(0.0, f64::max);
                if a.has_global_path && deviation > self.params.max_deviation_m {
                    let detail =
                        format!("the way round leaves the global path by {deviation:.2} m");
                    self.request_plan(robot, "deviation", detail, now_s, out);
                    return;
                }
                let Some(a) = self.active.as_mut() else {
                    return;
                };
                let rest_from = if target_is_wp {
                    a.route_next + 1
                } else {
                    a.route_next
                };
                let mut reference: Vec<RefPoint> = path
                    .iter()
                    .map(|&p| RefPoint {
                        p,
                        route_index: None,
                    })
                    .collect();
                if target_is_wp {
                    if let Some(last) = reference.last_mut() {
                        last.route_index = Some(a.route_next);
                    }
                }
                reference.extend((rest_from..a.route.len()).map(|i| RefPoint {
                    p: a.route[i],
                    route_index: Some(i),
                }));
                a.reference = reference;
                a.pending.clear();
                a.replace_next = true;
                a.block_attempts = 0;
                out.push(Output::LocalPath(path));
                let detail = format!("dodging the obstacle at ({:.2}, {:.2})", hit.x, hit.y);
                self.set_state(State::Dodging, detail, 0, now_s, out);
                self.maybe_send_batch(robot, now_s, out);
            }
            None => self.blocked_attempt(robot, hit, now_s, out),
        }
    }

    /// Grid A* from the robot to `target`, string-pulled into a polyline
    /// starting at the robot and ending at `target`.
    fn search_path(
        search: &mut GridSearch,
        grid: &LocalGrid,
        robot: Point,
        target: Point,
    ) -> Option<Vec<Point>> {
        let start_cell = grid.cell_of(robot)?;
        let goal_cell = grid.cell_of(target)?;
        let start = if grid.is_blocked(robot) {
            let reach = ((grid.inflation_m() / grid.cell_m()).ceil() as usize).max(1);
            grid.nearest_free(start_cell, reach)?
        } else {
            start_cell
        };
        let result = search
            .find_path(grid, start, goal_cell, &Limits::default())
            .ok()?;
        if result.status != SearchStatus::Found {
            return None;
        }
        let mut cells: Vec<Point> = result
            .path
            .iter()
            .map(|&(c, r)| grid.cell_center(c, r))
            .collect();
        if let Some(last) = cells.last_mut() {
            *last = target;
        }
        let clearance = grid.obstacle_distance(robot);
        let mut out = vec![robot];
        let mut anchor = robot;
        let mut i = 0;
        while i < cells.len() {
            // Go as far along the cells as the straight line stays free.
            let mut j = i;
            while j + 1 < cells.len()
                && Self::segment_blocked(grid, anchor, cells[j + 1], clearance, 0.0).is_none()
            {
                j += 1;
            }
            anchor = cells[j];
            out.push(anchor);
            i = j + 1;
        }
        Some(out)
    }

    fn blocked_attempt(&mut self, robot: Point, hit: Point, now_s: f64, out: &mut Vec<Output>) {
        let Some(a) = self.active.as_mut() else {
            return;
        };
        a.block_attempts += 1;
        let attempt = a.block_attempts;
        let first = self.state != State::Replanning;
        if attempt > self.params.max_replan {
            let detail = format!(
                "no local way round the obstacle at ({:.2}, {:.2}) after {} retries",
                hit.x,
                hit.y,
                attempt - 1
            );
            self.request_plan(robot, "no local way round", detail, now_s, out);
            return;
        }
        a.pending.clear();
        a.replace_next = true;
        if first {
            out.push(Output::Stop {
                reason: "no local way round: retrying".into(),
            });
        }
        let reduced = (self.local_safety_m * (1.0 - self.params.reduce_percent / 100.0))
            .max(self.min_safety_m);
        self.local_safety_m = reduced;
        self.safety_reductions += 1;
        out.push(Output::Safety(SafetyChange::Reduce {
            percent: self.params.reduce_percent.round() as u32,
        }));
        let detail = format!(
            "no local way round the obstacle at ({:.2}, {:.2}): retry {attempt}/{} with local safety {:.2} m",
            hit.x, hit.y, self.params.max_replan, reduced
        );
        self.set_state(State::Replanning, detail, 0, now_s, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A base that drives through its queue at `step_m` per tick, like the
    /// simulator with an ideal controller.
    struct Sim {
        planner: Planner,
        robot: Point,
        queue: VecDeque<Point>,
        now: f64,
        outputs: Vec<Output>,
        obstacles: Vec<Disc>,
    }

    impl Sim {
        fn new(params: Params, robot: Point) -> Self {
            let mut planner = Planner::new(params);
            let outputs = planner.on_pose(robot, 0.0);
            Self {
                planner,
                robot,
                queue: VecDeque::new(),
                now: 0.0,
                outputs,
                obstacles: Vec::new(),
            }
        }
        fn apply(&mut self, outs: Vec<Output>) {
            let no_map = outs
                .iter()
                .any(|o| matches!(o, Output::RequestWindow { .. }));
            for o in &outs {
                match o {
                    Output::Setpoints {
                        setpoints, replace, ..
                    } => {
                        if *replace {
                            self.queue.clear();
                        }
                        self.queue.extend(setpoints.iter().map(|s| s.point));
                    }
                    Output::Stop { .. } => self.queue.clear(),
                    _ => {}
                }
            }
            self.outputs.extend(outs);
            if no_map {
                // No map service in these tests: it answers at once that there is none.
                let outs = self.planner.window_unavailable(self.now);
                self.apply(outs);
            }
        }
        fn goal(&mut self, waypoints: &[(f64, f64)], use_sensors: bool) {
            let waypoints: Vec<Point> = waypoints.iter().map(|&(x, y)| Point::new(x, y)).collect();
            let goal = Goal {
                id: 7,
                goal: *waypoints.last().unwrap(),
                waypoints,
                use_sensors,
                goal_margin_m: None,
            };
            let outs = self.planner.set_goal(goal, self.now);
            self.apply(outs);
        }
        fn tick(&mut self, step_m: f64) {
            self.now += 0.1;
            let mut left = step_m;
            while left > 0.0 {
                let Some(&next) = self.queue.front() else {
                    break;
                };
                let d = self.robot.distance(next);
                if d <= left {
                    self.robot = next;
                    self.queue.pop_front();
                    left -= d;
                } else {
                    self.robot = self.robot.lerp(next, left / d);
                    left = 0.0;
                }
            }
            let outs = self.planner.on_pose(self.robot, self.now);
            self.apply(outs);
            let obstacles = self.obstacles.clone();
            let outs = self.planner.on_obstacles(&obstacles, self.now);
            self.apply(outs);
        }
        fn run_until(&mut self, state: State, ticks: usize) -> usize {
            for n in 0..ticks {
                if self.planner.state() == state {
                    return n;
                }
                self.tick(0.05);
            }
            panic!(
                "not {state:?} after {ticks} ticks at {:?}: {:?}, outputs {:?}, setpoints {:?}",
                self.robot,
                self.planner.state(),
                self.statuses(),
                self.setpoints()
            );
        }
        fn statuses(&self) -> Vec<(State, String, u32)> {
            self.outputs
                .iter()
                .filter_map(|o| match o {
                    Output::Status(s) => Some((s.state, s.detail.clone(), s.error_code)),
                    _ => None,
                })
                .collect()
        }
        fn setpoints(&self) -> Vec<(Vec<Point>, bool)> {
            self.outputs
                .iter()
                .filter_map(|o| match o {
                    Output::Setpoints {
                        setpoints, replace, ..
                    } => Some((setpoints.iter().map(|s| s.point).collect(), *replace)),
                    _ => None,
                })
                .collect()
        }
    }

    fn disc(x: f64, y: f64, r: f64) -> Disc {
        Disc {
            center: Point::new(x, y),
            radius_m: r,
            id: 0,
        }
    }

    /// Coarser cells keep the unoptimised test build quick.
    fn params() -> Params {
        Params {
            cell_m: 0.04,
            ..Params::default()
        }
    }

    #[test]
    fn follows_a_path_in_batches_with_overlap_and_arrives() {
        let mut sim = Sim::new(params(), Point::new(0.0, 1.0));
        sim.goal(&[(0.0, 1.0), (5.0, 1.0), (5.0, 4.0)], true);
        let first = sim.setpoints();
        assert_eq!(first.len(), 1, "one batch at once");
        let (points, replace) = &first[0];
        assert!(*replace, "a new goal replaces the queue");
        // In range (2 m) minus the overlap (0.5 m): up to 1.5 m ahead.
        let far = points
            .iter()
            .map(|p| p.distance(Point::new(0.0, 1.0)))
            .fold(0.0, f64::max);
        assert!(
            (1.1..=1.5 + 1e-9).contains(&far),
            "first batch reaches {far} m"
        );
        sim.run_until(State::Arrived, 400);
        let batches = sim.setpoints();
        assert!(batches.len() > 5, "appended as the robot advances");
        assert!(batches[1..].iter().all(|(_, replace)| !replace));
        let all: Vec<Point> = batches.iter().flat_map(|(p, _)| p.clone()).collect();
        assert!(
            all.contains(&Point::new(5.0, 1.0)),
            "the corner waypoint is a setpoint"
        );
        assert_eq!(all.last(), Some(&Point::new(5.0, 4.0)));
        for w in all.windows(2) {
            assert!(w[0].distance(w[1]) <= 0.4 + 1e-9, "spacing {:?}", w);
        }
    }

    #[test]
    fn obstacle_on_the_path_is_dodged_without_touching_it() {
        let mut sim = Sim::new(params(), Point::new(0.5, 2.0));
        sim.goal(&[(0.5, 2.0), (8.0, 2.0)], true);
        sim.tick(0.05);
        sim.obstacles = vec![disc(2.2, 2.0, 0.15)];
        sim.tick(0.05);
        let batches = sim.setpoints();
        let (dodge, replace) = batches.last().unwrap();
        assert!(*replace, "the dodge replaces the queue");
        assert_eq!(sim.planner.state(), State::Dodging);
        let inflation = 0.2 + 0.6 + 0.15;
        assert!(dodge
            .iter()
            .all(|p| p.distance(Point::new(2.2, 2.0)) >= inflation - 0.03));
        let mut closest = f64::INFINITY;
        for _ in 0..400 {
            sim.tick(0.05);
            closest = closest.min(sim.robot.distance(Point::new(2.2, 2.0)));
            if sim.planner.state() == State::Arrived {
                break;
            }
        }
        assert_eq!(sim.planner.state(), State::Arrived);
        assert!(
            closest >= inflation - 0.05,
            "passed {closest} m from the obstacle centre"
        );
        let states: Vec<State> = sim.statuses().iter().map(|s| s.0).collect();
        assert!(states.contains(&State::Dodging) && states.contains(&State::Following));
    }

    #[test]
    fn obstacle_in_the_robot_zone_stops_at_once_then_resumes() {
        let mut sim = Sim::new(params(), Point::new(0.0, 0.0));
        sim.goal(&[(0.0, 0.0), (4.0, 0.0)], true);
        sim.tick(0.05);
        let outs = sim
            .planner
            .on_obstacles(&[disc(sim.robot.x - 0.25, 0.0, 0.1)], sim.now);
        assert!(
            matches!(outs.first(), Some(Output::Stop { .. })),
            "stop first: {outs:?}"
        );
        let status = outs.iter().find_map(|o| {
            if let Output::Status(s) = o {
                Some(s.clone())
            } else {
                None
            }
        });
        let status = status.unwrap();
        assert_eq!(
            (status.state, status.error_code),
            (State::Stopped, code::OBSTACLE_IN_ROBOT_ZONE)
        );
        assert!(status.detail.contains("robot zone"));
        sim.apply(outs);
        sim.obstacles.clear();
        sim.run_until(State::Arrived, 300);
        let details: Vec<String> = sim.statuses().into_iter().map(|s| s.1).collect();
        assert!(
            details.iter().any(|d| d.contains("resuming")),
            "{details:?}"
        );
    }

    #[test]
    fn no_way_round_retries_locally_then_asks_the_global_planner_then_blocks() {
        let mut sim = Sim::new(params(), Point::new(1.0, 1.0));
        sim.goal(&[(1.0, 1.0), (6.0, 1.0)], true);
        // A closed ring of obstacles round the robot, 1.5 m away.
        sim.obstacles = (0..24)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 24.0;
                disc(1.0 + 1.5 * a.cos(), 1.0 + 1.5 * a.sin(), 0.2)
            })
            .collect();
        let mut request = None;
        for _ in 0..10 {
            sim.tick(0.0);
            request = sim.outputs.iter().find_map(|o| match o {
                Output::RequestPlan {
                    request_id,
                    extra,
                    start,
                    ..
                } => Some((*request_id, extra.len(), *start)),
                _ => None,
            });
            if request.is_some() {
                break;
            }
        }
        let (id, extra, start) = request.expect("a replan request after the local retries");
        assert_eq!(extra, 24, "with the sensed obstacles");
        assert!(start.distance(Point::new(1.0, 1.0)) < 0.3);
        let retries: Vec<String> = sim
            .statuses()
            .into_iter()
            .filter(|s| s.1.contains("retry"))
            .map(|s| s.1)
            .collect();
        assert_eq!(retries.len(), 3, "{retries:?}");
        assert!(retries[2].contains("retry 3/3"));
        let reductions = sim
            .outputs
            .iter()
            .filter(|o| matches!(o, Output::Safety(SafetyChange::Reduce { .. })))
            .count();
        assert_eq!(reductions, 3);
        assert!(sim.planner.local_safety_m() < 0.6 * 0.8 * 0.8 + 1e-9);
        let outs = sim
            .planner
            .on_plan_reply(id, PlanReply::Failed("no path".into()), sim.now);
        let status = outs.iter().find_map(|o| {
            if let Output::Status(s) = o {
                Some(s.clone())
            } else {
                None
            }
        });
        let status = status.unwrap();
        assert_eq!(
            (status.state, status.error_code),
            (State::Blocked, code::BLOCKED)
        );
        assert!(status.detail.contains("no path"), "{}", status.detail);
        assert_eq!(status.safety_reductions, 3);
        assert!(outs.iter().any(|o| matches!(o, Output::Stop { .. })));
    }

    #[test]
    fn a_global_replan_is_followed() {
        let mut sim = Sim::new(
            Params {
                max_replan: 0,
                ..params()
            },
            Point::new(1.0, 1.0),
        );
        sim.goal(&[(1.0, 1.0), (6.0, 1.0)], true);
        sim.obstacles = (0..24)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 24.0;
                disc(1.0 + 1.5 * a.cos(), 1.0 + 1.5 * a.sin(), 0.2)
            })
            .collect();
        sim.tick(0.0);
        let id = sim.outputs.iter().find_map(|o| match o {
            Output::RequestPlan { request_id, .. } => Some(*request_id),
            _ => None,
        });
        sim.obstacles.clear();
        let outs = sim.planner.on_obstacles(&[], sim.now);
        assert!(
            !outs.iter().any(|o| matches!(o, Output::Setpoints { .. })),
            "waits for the planner"
        );
        let path = vec![
            Point::new(1.0, 1.0),
            Point::new(1.0, 3.0),
            Point::new(6.0, 3.0),
        ];
        let outs = sim
            .planner
            .on_plan_reply(id.unwrap(), PlanReply::Path(path), sim.now);
        assert!(
            outs.iter()
                .any(|o| matches!(o, Output::Setpoints { replace: true, .. })),
            "{outs:?}"
        );
        sim.apply(outs);
        assert_eq!(sim.planner.state(), State::Following);
        sim.run_until(State::Arrived, 400);
        assert!(sim.robot.distance(Point::new(6.0, 3.0)) <= 0.2);
    }

    #[test]
    fn preempt_stops_and_clears_everything() {
        let mut sim = Sim::new(params(), Point::new(0.0, 0.0));
        sim.goal(&[(0.0, 0.0), (4.0, 0.0)], true);
        sim.tick(0.05);
        let outs = sim.planner.on_preempt("user takeover", sim.now);
        assert!(matches!(outs.first(), Some(Output::Stop { .. })));
        sim.apply(outs);
        assert_eq!(sim.planner.state(), State::Stopped);
        let before = sim.setpoints().len();
        for _ in 0..5 {
            sim.tick(0.05);
        }
        assert_eq!(
            sim.setpoints().len(),
            before,
            "nothing sent after a preempt"
        );
        sim.goal(&[(sim.robot.x, 0.0), (1.0, 2.0)], true);
        sim.run_until(State::Arrived, 300);
    }

    #[test]
    fn blind_guide_ignores_obstacles_and_free_navigation_needs_no_path() {
        let mut sim = Sim::new(params(), Point::new(0.0, 0.0));
        sim.goal(&[(0.0, 0.0), (3.0, 0.0)], false);
        sim.obstacles = vec![disc(1.5, 0.0, 0.2)];
        sim.run_until(State::Arrived, 200);
        assert!(sim
            .setpoints()
            .iter()
            .flat_map(|(p, _)| p.clone())
            .all(|p| p.y.abs() < 1e-9));

        let mut sim = Sim::new(params(), Point::new(0.0, 0.0));
        let goal = Goal {
            id: 3,
            waypoints: vec![],
            goal: Point::new(3.0, 1.0),
            use_sensors: true,
            goal_margin_m: None,
        };
        let outs = sim.planner.set_goal(goal, 0.0);
        sim.apply(outs);
        sim.obstacles = vec![disc(1.5, 0.5, 0.2)];
        sim.run_until(State::Arrived, 300);
    }

    #[test]
    fn too_far_from_the_global_path_asks_for_a_replan() {
        let mut sim = Sim::new(params(), Point::new(0.0, 0.0));
        sim.goal(&[(0.0, 0.0), (6.0, 0.0)], true);
        let outs = sim.planner.on_pose(Point::new(2.0, 1.8), 1.0);
        let asked = outs.iter().any(|o| matches!(o, Output::RequestPlan { .. }));
        assert!(asked, "{outs:?}");
        assert_eq!(sim.planner.state(), State::Replanning);
        let outs = sim
            .planner
            .tick(1.0 + Params::default().plan_timeout_s + 0.1);
        let blocked = outs
            .iter()
            .any(|o| matches!(o, Output::Status(s) if s.error_code == code::DEVIATION));
        assert!(blocked, "a replan with no answer blocks: {outs:?}");
    }

    #[test]
    fn an_obstacle_in_the_overlap_is_seen_before_the_robot_gets_there() {
        let mut sim = Sim::new(params(), Point::new(0.0, 0.0));
        sim.goal(&[(0.0, 0.0), (8.0, 0.0)], true);
        let sent = sim.setpoints()[0].0.clone();
        assert!(
            (sent.last().unwrap().x - 1.2).abs() < 1e-9,
            "1.6 and 2.0 held back: {sent:?}"
        );
        // Its safety band (0.9 m) covers the held-back points only.
        let obstacle = disc(1.9, 0.7, 0.1);
        assert!(sent.iter().all(|p| p.distance(obstacle.center) > 0.9));
        sim.obstacles = vec![obstacle];
        sim.tick(0.0);
        assert_eq!(sim.planner.state(), State::Dodging);
    }

    #[test]
    fn invalid_goal_is_rejected_with_a_reason() {
        let mut planner = Planner::new(Params::default());
        let goal = Goal {
            id: 9,
            waypoints: vec![],
            goal: Point::new(f64::NAN, 0.0),
            use_sensors: true,
            goal_margin_m: None,
        };
        let outs = planner.set_goal(goal, 0.0);
        let Some(Output::Status(s)) = outs.last() else {
            panic!("{outs:?}")
        };
        assert_eq!(
            (s.state, s.error_code),
            (State::Stopped, code::INVALID_GOAL)
        );
        assert!(s.detail.contains("not a finite number"));
    }
}

#[cfg(test)]
mod window_tests {
    use super::*;
    use crate::local_grid::cell;

    #[test]
    fn goes_round_a_static_wall_of_the_map_window() {
        let mut cells = vec![cell::FREE; 100 * 100];
        for row in 0..55 {
            for col in [30, 31] {
                cells[row * 100 + col] = cell::OBSTACLE;
            }
        }
        let window = StaticWindow {
            origin: Point::new(0.0, 0.0),
            cell_m: 0.1,
            width: 100,
            height: 100,
            cells,
            map_width_m: 10.0,
            map_height_m: 10.0,
        };
        let mut planner = Planner::new(Params::default());
        let mut robot = Point::new(1.5, 5.0);
        let mut queue: VecDeque<Point> = VecDeque::new();
        let mut now = 0.0;
        let mut outs = planner.on_window(window, now);
        outs.extend(planner.on_pose(robot, now));
        let goal = Goal {
            id: 1,
            waypoints: vec![robot, Point::new(5.0, 5.0)],
            goal: Point::new(5.0, 5.0),
            use_sensors: true,
            goal_margin_m: None,
        };
        outs.extend(planner.set_goal(goal, now));
        let mut dodges = 0;
        for _ in 0..600 {
            for o in outs.drain(..) {
                match o {
                    Output::Setpoints {
                        setpoints, replace, ..
                    } => {
                        if replace {
                            queue.clear();
                        }
                        queue.extend(setpoints.iter().map(|s| s.point));
                    }
                    Output::Stop { .. } => queue.clear(),
                    Output::Status(s) if s.state == State::Dodging => dodges += 1,
                    _ => {}
                }
            }
            if planner.state() == State::Arrived {
                break;
            }
            let mut left = 0.1;
            while let Some(&next) = queue.front() {
                let d = robot.distance(next);
                if d > left {
                    robot = robot.lerp(next, left / d);
                    break;
                }
                robot = next;
                left -= d;
                queue.pop_front();
            }
            now += 0.1;
            outs = planner.on_pose(robot, now);
            outs.extend(planner.on_progress(0, 0, queue.is_empty(), now));
        }
        assert_eq!(
            planner.state(),
            State::Arrived,
            "stuck at {robot:?} in {:?}",
            planner.state()
        );
        assert!(
            dodges <= 2,
            "{dodges} dodges: the way round should not be replanned over and over"
        );
    }
}
