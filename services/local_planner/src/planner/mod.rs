//! The local planner's state machine (the seed's 4.3.5.6): follow the path
//! in batches of setpoints, recheck the overlap, dodge with grid A*, and on
//! a blockage reduce the local safety, retry, ask the global planner and
//! finally report blocked. Inputs are plain method calls, outputs a list of
//! [`Output`]s the adapter turns into messages; nothing here knows Zenoh.

use crate::config::Params;
use crate::geometry::{distance_to_polyline, Point};
use crate::local_grid::{Disc, LocalGrid, StaticWindow};
use crate::search::GridSearch;
use std::collections::VecDeque;

mod batch;
mod dodge;
mod process;
mod reference;
mod sensing;
mod types;

pub use types::{code, Goal, Output, PlanReply, SafetyChange, Setpoint, State, StatusReport};

/// How long the first batch waits for the map service's window.
const WINDOW_WAIT_S: f64 = 0.5;

/// How long a sensed obstacle stays in the grid after it was last reported:
/// a visitor's echo that drops out of one sensor frame (a beam between two
/// legs, a turn) must not clear the way for that moment and let the robot
/// drive on at speed into it. Short, so that a
/// moving visitor leaves only a short trail.
const SENSED_HOLD_S: f64 = 0.5;

/// A waypoint where the path turns by more than this is a bend round an
/// obstacle, never skipped as already reached.
const BEND_RAD: f64 = 0.3;

/// From a sensed obstacle to a stop command: the sensors' period, about (the
/// braking reach counts the way driven meanwhile).
const REACTION_S: f64 = 0.1;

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
    max_speed_m_s: f64,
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
    /// The sensed discs that are not echoes of map obstacles: the ones in the
    /// grid, sent to the map service and to the global planner.
    kept: Vec<Disc>,
    /// The kept discs of the last `SENSED_HOLD_S`, by arrival time.
    recent: VecDeque<(f64, Vec<Disc>)>,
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
            kept: Vec::new(),
            recent: VecDeque::new(),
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

    /// The frame the base drives its queue in moved (the localizer corrected
    /// its map-from-odom transform): the rest of the way goes down again,
    /// from the robot, replacing the base's queue.
    pub fn resend_from_robot(&mut self, now_s: f64) -> Vec<Output> {
        let mut out = Vec::new();
        if let Some(robot) = self.robot {
            self.restart_from_robot(robot);
            self.process(now_s, &mut out);
        }
        out
    }

    /// Sensed obstacles: those within sensor range are kept (all of them,
    /// the robot may reverse), the others ignored. A frame that comes before
    /// the first pose is kept whole (the sensors see only their range): with
    /// sensors that report changes only, it may be the last one for a while.
    pub fn on_obstacles(&mut self, discs: &[Disc], now_s: f64) -> Vec<Output> {
        let mut out = Vec::new();
        let range = self.params.sensor_radius_m;
        let robot = self.robot;
        self.discs = discs
            .iter()
            .filter(|d| d.center.is_finite() && d.radius_m.is_finite() && d.radius_m >= 0.0)
            .filter(|d| robot.is_none_or(|r| d.center.distance(r) - d.radius_m <= range))
            .copied()
            .collect();
        // Echoes of the map's own obstacles are told apart from where they
        // were sensed; what is left is held for `SENSED_HOLD_S`.
        let kept = self.kept_discs();
        self.recent.push_back((now_s, kept.clone()));
        self.expire_held(now_s);
        self.grid_inputs_changed = true;
        self.process(now_s, &mut out);
        // After the reaction: a stop or a dodge goes out first. Sent even
        // when empty: each update is one of the map service's forgetting
        // cycles, so what is no longer seen fades there too.
        out.push(Output::KeepObstacles(kept));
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
        let mut dropped = false;
        if let Some(a) = self.active.as_mut() {
            while a.pending.front().is_some_and(|p| {
                p.batch_id < batch_id || (p.batch_id == batch_id && p.index < next_index)
            }) {
                a.pending.pop_front();
            }
            // An idle report older than the newest batch sent is stale (it
            // crossed that batch on the way): the base is not done with it.
            if idle && a.pending.back().is_none_or(|p| batch_id >= p.batch_id) {
                // Idle with points still to drive: the base dropped its queue (a
                // watchdog) or has not got all of it yet (a batch split over a
                // serial line). Either way the way the base drives from here is
                // not the robot-to-next-point line the planner would check:
                // give it the rest again from where it is.
                dropped = !a.pending.is_empty();
                if !dropped || self.robot.is_none() {
                    a.pending.clear();
                    dropped = false;
                }
            }
        }
        if let (true, Some(robot)) = (dropped, self.robot) {
            self.restart_from_robot(robot);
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

    /// True while there is a goal to work on: only then does the planner
    /// need [`Planner::tick`] (idle, it waits for a message and does nothing).
    pub fn is_active(&self) -> bool {
        self.active.is_some()
    }

    /// Drives retries, timeouts and the hold of sensed obstacles when nothing
    /// else arrives (only needed while [`Planner::is_active`]).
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
}

#[cfg(test)]
mod tests;
