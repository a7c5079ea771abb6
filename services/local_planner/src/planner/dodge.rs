//! Checking the way ahead, dodging with grid A*, and the blockage sequence
//! (reduced safety retries, global replan).

use super::{Active, Output, Planner, RefPoint, SafetyChange, State};
use crate::geometry::{distance_to_polyline, split_segment, toward, Point};
use crate::local_grid::LocalGrid;
use crate::search::{GridSearch, Limits, Status as SearchStatus};

/// How deep in a map obstacle's band (at most) a way may go before it counts
/// as blocked: the corner a base cuts off a bend of its path.
const CUT_BEND_M: f64 = 0.10;

impl Planner {
    /// A point is blocked when it is deeper than `slack_m` in the safety
    /// band of an obstacle (a map obstacle's band: deeper than `slack_m` plus
    /// the window's edge error) and nearer that same obstacle than the robot
    /// is now: a robot already inside a band may still move away from it,
    /// but never toward it. Per obstacle: judged against the robot's nearest
    /// obstacle instead, a robot 5 cm from one visitor (or a wall) could
    /// creep up to 5 cm of another.
    pub(super) fn blocked_at(grid: &LocalGrid, p: Point, robot: Point, slack_m: f64) -> bool {
        let band = grid.inflation_m() - slack_m;
        // Checking a path (with slack), the map's own walls and cases block it
        // deeper in their band than people do: they never step out, and the
        // global path keeps the whole band from them, so a way a few cm inside
        // it is a base cutting a bend of that path (a controller passes
        // setpoints 15 cm wide where the path turns gently) or a pose that came
        // a little late, not an obstacle to go round. The map window's edge may
        // also lie half a window cell off the true one.
        let static_band = if slack_m > 0.0 {
            let inflation = grid.inflation_m();
            inflation - slack_m.max((0.125 * inflation).min(CUT_BEND_M)) - grid.static_error_m()
        } else {
            band
        };
        let map = grid.static_distance(p);
        if map < static_band && map < grid.static_distance(robot) - 1e-3 {
            return true;
        }
        grid.sensed_distance(p) < band
            && grid.sensed_discs().iter().any(|d| {
                let here = p.distance(d.center) - d.radius_m;
                here < band && here < robot.distance(d.center) - d.radius_m - 1e-3
            })
    }

    /// Paths are planned with the whole band but only given up when an
    /// obstacle comes this much deeper into it: without this hysteresis a
    /// path along the band's edge would be replanned at every cycle.
    pub(super) fn slack_m(grid: &LocalGrid) -> f64 {
        (2.5 * grid.cell_m()).max(0.05)
    }

    pub(super) fn segment_blocked(
        grid: &LocalGrid,
        a: Point,
        b: Point,
        robot: Point,
        slack_m: f64,
    ) -> Option<Point> {
        let steps = (a.distance(b) / (grid.cell_m() * 0.5)).ceil().max(1.0) as usize;
        (0..=steps)
            .map(|k| a.lerp(b, k as f64 / steps as f64))
            .find(|&p| Self::blocked_at(grid, p, robot, slack_m))
    }

    /// The first blocked point on what the robot will drive: the queued
    /// setpoints, then the next stretch within sensor range (including the
    /// overlap, so it reacts before it gets there).
    pub(super) fn first_blocked_ahead(&self, robot: Point) -> Option<Point> {
        let (grid, a) = (self.grid.as_ref()?, self.active.as_ref()?);
        let ahead = self.preview(robot, a).into_iter().map(|(p, _, _)| p);
        let way = a.pending.iter().map(|p| p.point).chain(ahead);
        Self::first_blocked_on(grid, robot, way, robot, Self::slack_m(grid)).map(|(_, hit)| hit)
    }

    /// Along the polyline `from` -> `points`: the index of the first point
    /// whose stretch is blocked (with slack `slack_m`), and where.
    pub(super) fn first_blocked_on(
        grid: &LocalGrid,
        from: Point,
        points: impl IntoIterator<Item = Point>,
        robot: Point,
        slack_m: f64,
    ) -> Option<(usize, Point)> {
        let mut from = from;
        for (i, p) in points.into_iter().enumerate() {
            if let Some(hit) = Self::segment_blocked(grid, from, p, robot, slack_m) {
                return Some((i, hit));
            }
            from = p;
        }
        None
    }

    pub(super) fn request_plan(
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
            extra: self.kept_discs(),
        });
        self.set_state(
            State::Replanning,
            format!("asking the global planner: {detail}"),
            0,
            now_s,
            out,
        );
    }

    /// Where the way round ends and what follows it. First choice, a rejoin
    /// point past the obstacle: the first free point of the way (what the
    /// base has queued, then the reference) a band's width beyond the blocked
    /// point, within reach; the rest of the way follows it, so the robot
    /// comes back onto its path beyond the obstacle and not in front of it
    /// (a target off the path, on the line toward the next waypoint, could
    /// lie round another obstacle, and the way back from there undo the
    /// dodge). Else the next waypoint ([`Planner::toward_waypoint`]).
    pub(super) fn dodge_target(
        &self,
        robot: Point,
        hit: Point,
        grid: &LocalGrid,
        a: &Active,
    ) -> (Point, Vec<RefPoint>) {
        if let Some(rejoin) = self.rejoin_past(robot, hit, grid, a) {
            return rejoin;
        }
        let (target, target_is_wp) = self.toward_waypoint(robot, grid, a);
        let rest_from = if target_is_wp {
            a.route_next + 1
        } else {
            a.route_next
        };
        let mut rest = vec![RefPoint {
            p: target,
            route_index: target_is_wp.then_some(a.route_next),
        }];
        rest.extend((rest_from..a.route.len()).map(|i| RefPoint {
            p: a.route[i],
            route_index: Some(i),
        }));
        (target, rest)
    }

    /// The first free point of the way a band's width past `hit` and within
    /// reach, and the way's vertices after it (the first one: the point itself).
    fn rejoin_past(
        &self,
        robot: Point,
        hit: Point,
        grid: &LocalGrid,
        a: &Active,
    ) -> Option<(Point, Vec<RefPoint>)> {
        let reach = self.params.search_radius_m - 2.0 * self.params.cell_m;
        let mut way: Vec<RefPoint> = vec![RefPoint {
            p: robot,
            route_index: None,
        }];
        way.extend(a.pending.iter().map(|q| RefPoint {
            p: q.point,
            route_index: None,
        }));
        let sent = a.pending.back().map(|q| q.point);
        let skip = usize::from(a.reference.first().map(|r| r.p) == sent);
        way.extend(a.reference.iter().skip(skip).copied());
        // Where along the way the blocked point lies (its nearest point).
        let (mut best, mut hit_along, mut along) = (f64::INFINITY, 0.0, 0.0);
        for w in way.windows(2) {
            let (p, q) = (w[0].p, w[1].p);
            let len = p.distance(q);
            let t = if len > 1e-9 {
                (((hit.x - p.x) * (q.x - p.x) + (hit.y - p.y) * (q.y - p.y)) / (len * len))
                    .clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = hit.distance(p.lerp(q, t));
            if d < best {
                (best, hit_along) = (d, along + t * len);
            }
            along += len;
        }
        // The farthest free point of the way within reach, a band's width past
        // the obstacle at least: a rejoin just past a visitor walking the same
        // way is in their band again a moment later, and each cycle's new dodge
        // (or none, and less safety) followed the visitor down the path.
        let from_along = hit_along + grid.inflation_m();
        let mut best: Option<(Point, usize, bool)> = None;
        along = 0.0;
        'walk: for (k, w) in way.windows(2).enumerate() {
            let (p, q) = (w[0].p, w[1].p);
            let len = p.distance(q);
            let steps = (len / grid.cell_m()).ceil().max(1.0) as usize;
            for j in 1..=steps {
                let s = along + len * j as f64 / steps as f64;
                if s < from_along {
                    continue;
                }
                let c = p.lerp(q, j as f64 / steps as f64);
                if c.distance(robot) > reach {
                    break 'walk;
                }
                if !grid.is_blocked(c) {
                    best = Some((c, k, j == steps));
                }
            }
            along += len;
        }
        let (c, k, on_vertex) = best?;
        // On a vertex, it is that vertex; else the segment's end follows.
        let mut rest = vec![RefPoint {
            p: c,
            route_index: if on_vertex {
                way[k + 1].route_index
            } else {
                None
            },
        }];
        rest.extend(way.iter().skip(k + 1 + usize::from(on_vertex)).copied());
        Some((c, rest))
    }

    /// The fallback dodge target: the next global waypoint if within sensor
    /// range, else where the robot-to-waypoint line crosses the search
    /// radius; moved along the reference when it falls in an obstacle.
    fn toward_waypoint(&self, robot: Point, grid: &LocalGrid, a: &Active) -> (Point, bool) {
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

    pub(super) fn dodge(&mut self, robot: Point, hit: Point, now_s: f64, out: &mut Vec<Output>) {
        let (Some(grid), Some(a)) = (self.grid.as_ref(), self.active.as_ref()) else {
            return;
        };
        let (target, rest) = self.dodge_target(robot, hit, grid, a);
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
                // The way round (its last point is the target), then the rest.
                let mut reference: Vec<RefPoint> = path
                    .iter()
                    .take(path.len().saturating_sub(1))
                    .map(|&p| RefPoint {
                        p,
                        route_index: None,
                    })
                    .collect();
                reference.extend(rest);
                a.reference = reference;
                a.pending.clear();
                a.replace_next = true;
                a.block_attempts = 0;
                out.push(Output::LocalPath(path));
                let detail = format!(
                    "dodging the obstacle at ({:.2}, {:.2}): map {:.2} m, sensed {:.2} m away",
                    hit.x,
                    hit.y,
                    grid.static_distance(hit),
                    grid.sensed_distance(hit)
                );
                self.set_state(State::Dodging, detail, 0, now_s, out);
                self.maybe_send_batch(robot, now_s, out);
            }
            None => self.blocked_attempt(robot, hit, now_s, out),
        }
    }

    /// Grid A* from the robot to `target`, string-pulled into a polyline
    /// starting at the robot and ending at `target`.
    pub(super) fn search_path(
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
        let clear =
            |from: Point, to: Point| Self::segment_blocked(grid, from, to, robot, 0.0).is_none();
        let last = cells.len().saturating_sub(1);
        let mut out = vec![robot];
        let mut anchor = robot;
        let mut i = 0;
        while i < cells.len() {
            // Go as far along the cells as a straight line from the anchor
            // stays free: galloping (1, 2, 4... cells on), then bisecting
            // between the farthest clear cell and the first blocked one. Each
            // test walks a whole segment, so testing every cell in turn was
            // quadratic in the way's length (15 ms on a long dodge); this is
            // a few tests per corner. Every segment kept is tested clear.
            let (mut good, mut bad, mut step) = (i, cells.len(), 1);
            while good < last {
                let probe = (good + step).min(last);
                if clear(anchor, cells[probe]) {
                    good = probe;
                    step *= 2;
                } else {
                    bad = probe;
                    break;
                }
            }
            while bad - good > 1 {
                let mid = (good + bad) / 2;
                if clear(anchor, cells[mid]) {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
            anchor = cells[good];
            out.push(anchor);
            i = good + 1;
        }
        Some(out)
    }

    pub(super) fn blocked_attempt(
        &mut self,
        robot: Point,
        hit: Point,
        now_s: f64,
        out: &mut Vec<Output>,
    ) {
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
        // The stop drops the base's queue: split again from the robot.
        self.restart_from_robot(robot);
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
