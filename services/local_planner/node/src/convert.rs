//! Conversions between the protobuf messages and the planner's domain types,
//! validated once at the boundary: errors name the message and the field.

use crate::frames::Rigid;
use guia_local_planner::geometry::Point;
use guia_local_planner::local_grid::{Disc, LocalGrid, StaticWindow};
use guia_local_planner::planner::{Goal, PlanReply, SafetyChange, Setpoint, State, StatusReport};
use guia_proto::base::v1 as base;
use guia_proto::common::v1 as common;
use guia_proto::localizer::v1 as localizer;
use guia_proto::map::v1 as map;
use guia_proto::nav::v1 as nav;

pub const FRAME: &str = "map";
/// The base's own frame: its odometry, its setpoints, what it senses.
pub const ODOM: &str = "odom";

fn point(p: &common::Point2, field: &str) -> Result<Point, String> {
    let out = Point::new(p.x_m, p.y_m);
    if out.is_finite() {
        Ok(out)
    } else {
        Err(format!("{field}: ({}, {}) is not finite", p.x_m, p.y_m))
    }
}

pub fn point2(p: Point) -> common::Point2 {
    common::Point2 { x_m: p.x, y_m: p.y }
}

fn check_frame(frame: &str, what: &str) -> Result<(), String> {
    if frame.is_empty() || frame == FRAME {
        Ok(())
    } else {
        Err(format!(
            "{what}.frame is {frame:?}; only \"map\" is supported"
        ))
    }
}

/// `localizer.v1.LocalizedPose`: the localizer's word on where the robot is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Localized {
    /// The robot on the map.
    pub robot: Point,
    /// Map from odom: `pose * inverse(odom)`.
    pub map_from_odom: Rigid,
    /// The mode lets the robot drive (tracking, or odometry only).
    pub drivable: bool,
}

fn rigid(p: &common::Pose2D, frame: &str, what: &str) -> Result<Rigid, String> {
    if !(p.frame.is_empty() || p.frame == frame) {
        return Err(format!("{what}.frame is {:?}; must be {frame:?}", p.frame));
    }
    if !(p.x_m.is_finite() && p.y_m.is_finite() && p.yaw_rad.is_finite()) {
        return Err(format!(
            "{what}: ({}, {}, {}) is not finite",
            p.x_m, p.y_m, p.yaw_rad
        ));
    }
    Ok(Rigid::new(p.x_m, p.y_m, p.yaw_rad))
}

pub fn localized(msg: &localizer::LocalizedPose) -> Result<Localized, String> {
    let pose = msg.pose.as_ref().ok_or("LocalizedPose.pose is missing")?;
    let odom = msg.odom.as_ref().ok_or("LocalizedPose.odom is missing")?;
    let map_pose = rigid(pose, FRAME, "LocalizedPose.pose")?;
    let odom_pose = rigid(odom, ODOM, "LocalizedPose.odom")?;
    use localizer::LocalizerMode as M;
    let drivable = match msg.mode() {
        M::Tracking | M::Odometry => true,
        M::Lost | M::Relocalizing => false,
        M::Unspecified => return Err("LocalizedPose.mode is UNSPECIFIED".into()),
    };
    Ok(Localized {
        robot: Point::new(map_pose.x, map_pose.y),
        map_from_odom: map_pose.compose(odom_pose.inverse()),
        drivable,
    })
}

/// `nav.v1.NavGoal` -> [`Goal`]: a path to follow, or only `goal`.
pub fn goal(msg: &nav::NavGoal) -> Result<Goal, String> {
    let mut waypoints = Vec::new();
    if let Some(path) = &msg.path {
        check_frame(&path.frame, "NavGoal.path")?;
        for (i, p) in path.waypoints.iter().enumerate() {
            waypoints.push(point(p, &format!("NavGoal.path.waypoints[{i}]"))?);
        }
    }
    let goal = match (&msg.goal, waypoints.last()) {
        (Some(g), _) => point(g, "NavGoal.goal")?,
        (None, Some(last)) => *last,
        (None, None) => return Err("NavGoal has neither `path.waypoints` nor `goal`".into()),
    };
    if waypoints.len() == 1 {
        return Err("NavGoal.path.waypoints has 1 point; a path needs 2 or more (or none)".into());
    }
    if msg.goal_margin_m < 0.0 || !msg.goal_margin_m.is_finite() {
        return Err(format!(
            "NavGoal.goal_margin_m is {}; must be 0 (default) or positive",
            msg.goal_margin_m
        ));
    }
    Ok(Goal {
        id: msg.goal_id,
        waypoints,
        goal,
        use_sensors: msg.use_sensors,
        goal_margin_m: (msg.goal_margin_m > 0.0).then_some(msg.goal_margin_m),
    })
}

pub fn disc(o: &base::SensedObstacle, field: &str) -> Result<Disc, String> {
    let center = o
        .center
        .as_ref()
        .ok_or_else(|| format!("{field}.center is missing"))?;
    let center = point(center, &format!("{field}.center"))?;
    if !(o.radius_m.is_finite() && o.radius_m >= 0.0) {
        return Err(format!(
            "{field}.radius_m is {}; must be zero or more",
            o.radius_m
        ));
    }
    Ok(Disc {
        center,
        radius_m: o.radius_m,
        id: o.id,
    })
}

/// `base.v1.SensedObstacles` -> discs on the map: a frame in `odom` goes
/// through `map_from_odom` (one in `map`, or unnamed, is taken as it is).
pub fn obstacles(msg: &base::SensedObstacles, map_from_odom: Rigid) -> Result<Vec<Disc>, String> {
    let to_map = match msg.frame.as_str() {
        "" | FRAME => Rigid::IDENTITY,
        ODOM => map_from_odom,
        other => {
            return Err(format!(
                "SensedObstacles.frame is {other:?}; must be \"odom\" or \"map\""
            ))
        }
    };
    msg.obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| {
            disc(o, &format!("SensedObstacles.obstacles[{i}]")).map(|d| Disc {
                center: to_map.apply(d.center),
                ..d
            })
        })
        .collect()
}

pub fn sensed(d: &Disc) -> base::SensedObstacle {
    base::SensedObstacle {
        center: Some(point2(d.center)),
        radius_m: d.radius_m,
        id: d.id,
    }
}

/// `map.v1.GridReply` -> [`StaticWindow`].
pub fn window(reply: &map::GridReply) -> Result<StaticWindow, String> {
    if let Some(e) = reply.error.as_ref().filter(|e| e.code != 0) {
        return Err(format!("map/grid answered error {}: {}", e.code, e.reason));
    }
    let grid = reply.grid.as_ref().ok_or("GridReply.grid is missing")?;
    let info = reply.info.as_ref().ok_or("GridReply.info is missing")?;
    let (w, h) = (grid.width as usize, grid.height as usize);
    if grid.cells.len() != w * h {
        return Err(format!(
            "GridReply.grid.cells has {} bytes for {w} x {h} cells",
            grid.cells.len()
        ));
    }
    if !(grid.cell_m.is_finite() && grid.cell_m > 0.0) {
        return Err(format!("GridReply.grid.cell_m is {}", grid.cell_m));
    }
    Ok(StaticWindow {
        origin: point(
            &common::Point2 {
                x_m: grid.origin_x_m,
                y_m: grid.origin_y_m,
            },
            "GridReply.grid.origin",
        )?,
        cell_m: grid.cell_m,
        width: w,
        height: h,
        cells: grid.cells.clone(),
        map_width_m: info.width_m,
        map_height_m: info.height_m,
    })
}

pub fn plan_reply(result: &nav::PlanResult) -> PlanReply {
    if result.status() != nav::PlanStatus::Ok {
        let reason = result
            .error
            .as_ref()
            .map_or(String::new(), |e| format!(" ({}: {})", e.code, e.reason));
        return PlanReply::Failed(format!("{:?}{reason}", result.status()));
    }
    let Some(path) = &result.path else {
        return PlanReply::Failed("PlanResult.path is missing".into());
    };
    let points: Result<Vec<Point>, String> = path
        .waypoints
        .iter()
        .enumerate()
        .map(|(i, p)| point(p, &format!("PlanResult.path.waypoints[{i}]")))
        .collect();
    match points {
        Ok(points) => PlanReply::Path(points),
        Err(e) => PlanReply::Failed(e),
    }
}

/// The planner's map-frame setpoints as a batch in the base's frame, with
/// its stamp and the lease it holds the base's queue by.
pub fn batch(
    batch_id: u64,
    setpoints: &[Setpoint],
    replace: bool,
    (stamp_s, lease_s): (f64, f64),
    odom_from_map: Rigid,
) -> base::SetpointBatch {
    base::SetpointBatch {
        batch_id,
        setpoints: setpoints
            .iter()
            .map(|s| base::Setpoint {
                point: Some(point2(odom_from_map.apply(s.point))),
                max_speed_m_s: s.max_speed_m_s,
            })
            .collect(),
        replace,
        stamp_s,
        frame: ODOM.into(),
        lease_s,
    }
}

pub fn state(s: State) -> nav::LocalState {
    match s {
        State::Idle => nav::LocalState::Idle,
        State::Following => nav::LocalState::Following,
        State::Dodging => nav::LocalState::Dodging,
        State::Replanning => nav::LocalState::Replanning,
        State::Arrived => nav::LocalState::Arrived,
        State::Blocked => nav::LocalState::Blocked,
        State::Stopped => nav::LocalState::Stopped,
    }
}

pub fn status(r: &StatusReport) -> nav::LocalStatus {
    nav::LocalStatus {
        goal_id: r.goal_id,
        state: state(r.state) as i32,
        detail: r.detail.clone(),
        r#where: Some(point2(r.at)),
        deviation_m: r.deviation_m,
        max_speed_m_s: r.max_speed_m_s,
        local_replans: r.local_replans,
        global_replans: r.global_replans,
        safety_reductions: r.safety_reductions,
        stamp_s: r.stamp_s,
        error: (r.error_code != 0).then(|| common::Error {
            code: r.error_code,
            reason: r.detail.clone(),
        }),
    }
}

pub fn polyline(points: &[Point], stamp_s: f64) -> nav::Polyline {
    nav::Polyline {
        points: points.iter().map(|&p| point2(p)).collect(),
        stamp_s,
        frame: FRAME.into(),
    }
}

pub fn plan_request(
    request_id: u64,
    start: Point,
    goal: Point,
    extra: &[Disc],
) -> nav::PlanRequest {
    nav::PlanRequest {
        request_id,
        start: Some(point2(start)),
        goal: Some(point2(goal)),
        extra_obstacles: extra.iter().map(sensed).collect(),
        requester: "local_planner".into(),
        ..Default::default()
    }
}

pub fn safety_request(change: SafetyChange) -> map::SafetyRequest {
    let (change, percent) = match change {
        SafetyChange::Reduce { percent } => (map::SafetyChange::Reduce, percent),
        SafetyChange::Restore => (map::SafetyChange::Restore, 0),
    };
    map::SafetyRequest {
        scope: map::SafetyScope::Local as i32,
        change: change as i32,
        percent,
    }
}

pub fn grid(g: &LocalGrid, stamp_s: f64) -> map::Grid {
    map::Grid {
        origin_x_m: g.origin().x,
        origin_y_m: g.origin().y,
        cell_m: g.cell_m(),
        width: g.size() as u32,
        height: g.size() as u32,
        cells: g.cell_values(),
        stamp_s,
        frame: FRAME.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> common::Point2 {
        common::Point2 { x_m: x, y_m: y }
    }

    #[test]
    fn goal_with_a_path_or_only_a_goal() {
        let msg = nav::NavGoal {
            goal_id: 4,
            path: Some(nav::Path {
                waypoints: vec![p(0.0, 0.0), p(2.0, 0.0)],
                ..Default::default()
            }),
            goal: None,
            use_sensors: true,
            goal_margin_m: 0.0,
        };
        let g = goal(&msg).unwrap();
        assert_eq!(
            (g.id, g.goal, g.waypoints.len(), g.goal_margin_m),
            (4, Point::new(2.0, 0.0), 2, None)
        );
        let msg = nav::NavGoal {
            goal: Some(p(1.0, 1.0)),
            goal_margin_m: 0.3,
            ..Default::default()
        };
        let g = goal(&msg).unwrap();
        assert!(g.waypoints.is_empty() && !g.use_sensors && g.goal_margin_m == Some(0.3));
    }

    #[test]
    fn bad_messages_name_the_field() {
        let err = goal(&nav::NavGoal::default()).unwrap_err();
        assert!(err.contains("neither"), "{err}");
        let msg = nav::NavGoal {
            path: Some(nav::Path {
                waypoints: vec![p(0.0, 0.0), p(f64::NAN, 0.0)],
                ..Default::default()
            }),
            ..Default::default()
        };
        assert!(goal(&msg)
            .unwrap_err()
            .starts_with("NavGoal.path.waypoints[1]"));
        let msg = base::SensedObstacles {
            obstacles: vec![base::SensedObstacle {
                center: None,
                radius_m: 0.1,
                id: 0,
            }],
            ..Default::default()
        };
        assert_eq!(
            obstacles(&msg, Rigid::IDENTITY).unwrap_err(),
            "SensedObstacles.obstacles[0].center is missing"
        );
        let reply = map::GridReply {
            info: Some(map::MapInfo::default()),
            grid: Some(map::Grid {
                width: 2,
                height: 2,
                cell_m: 0.1,
                cells: vec![1; 3],
                ..Default::default()
            }),
            error: None,
        };
        assert_eq!(
            window(&reply).unwrap_err(),
            "GridReply.grid.cells has 3 bytes for 2 x 2 cells"
        );
        let wrong = localizer::LocalizedPose {
            pose: Some(common::Pose2D {
                frame: "odom".into(),
                ..Default::default()
            }),
            odom: Some(common::Pose2D::default()),
            mode: localizer::LocalizerMode::Tracking as i32,
            ..Default::default()
        };
        assert_eq!(
            localized(&wrong).unwrap_err(),
            "LocalizedPose.pose.frame is \"odom\"; must be \"map\""
        );
        let no_mode = localizer::LocalizedPose {
            mode: 0,
            ..wrong.clone()
        };
        assert!(localized(&no_mode).is_err());
    }

    fn pose2d(x: f64, y: f64, yaw: f64, frame: &str) -> common::Pose2D {
        common::Pose2D {
            x_m: x,
            y_m: y,
            yaw_rad: yaw,
            stamp_s: 0.0,
            frame: frame.into(),
        }
    }

    #[test]
    fn odometry_frame_things_go_through_the_localizer_transform() {
        // The odometry says (2, 0, 0); the localizer says the robot is at (2, 1, 0).
        let msg = localizer::LocalizedPose {
            pose: Some(pose2d(2.0, 1.0, 0.0, "map")),
            odom: Some(pose2d(2.0, 0.0, 0.0, "odom")),
            mode: localizer::LocalizerMode::Relocalizing as i32,
            ..Default::default()
        };
        let l = localized(&msg).unwrap();
        assert!(!l.drivable && l.robot == Point::new(2.0, 1.0));
        let seen = base::SensedObstacles {
            obstacles: vec![base::SensedObstacle {
                center: Some(p(3.0, 0.0)),
                radius_m: 0.1,
                id: 7,
            }],
            frame: "odom".into(),
            ..Default::default()
        };
        let discs = obstacles(&seen, l.map_from_odom).unwrap();
        assert!(discs[0].center.distance(Point::new(3.0, 1.0)) < 1e-12 && discs[0].id == 7);
        let sp = [Setpoint {
            point: Point::new(3.0, 1.0),
            max_speed_m_s: 0.3,
        }];
        let b = batch(1, &sp, true, (0.0, 0.25), l.map_from_odom.inverse());
        let q = b.setpoints[0].point.as_ref().unwrap();
        assert!((q.x_m - 3.0).abs() < 1e-12 && q.y_m.abs() < 1e-12 && b.frame == "odom");
        assert!((b.lease_s - 0.25).abs() < 1e-12);
        let bad = base::SensedObstacles {
            frame: "base_link".into(),
            ..seen
        };
        assert!(obstacles(&bad, l.map_from_odom)
            .unwrap_err()
            .contains("base_link"));
    }

    #[test]
    fn plan_results_become_replies() {
        let ok = nav::PlanResult {
            status: nav::PlanStatus::Ok as i32,
            path: Some(nav::Path {
                waypoints: vec![p(0.0, 0.0), p(1.0, 0.0)],
                ..Default::default()
            }),
            ..Default::default()
        };
        assert_eq!(
            plan_reply(&ok),
            PlanReply::Path(vec![Point::new(0.0, 0.0), Point::new(1.0, 0.0)])
        );
        let no = nav::PlanResult {
            status: nav::PlanStatus::NoPath as i32,
            error: Some(common::Error {
                code: 201,
                reason: "no way".into(),
            }),
            ..Default::default()
        };
        assert_eq!(
            plan_reply(&no),
            PlanReply::Failed("NoPath (201: no way)".into())
        );
    }
}
