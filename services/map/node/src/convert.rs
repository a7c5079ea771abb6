//! The map service's protobuf conversions: the model's types to and from the
//! `guia.map.v1` messages, and the replies of each queryable.

use std::path::PathBuf;

use guia_map::grid::Grid;
use guia_map::inflate::Inflation;
use guia_map::model::ObstacleKind;
use guia_map::safety::{Change, Scope};
use guia_map::state::MapState;
use guia_map::{Beacon, Point};
use guia_proto::common::v1 as pc;
use guia_proto::map::v1 as pm;

/// Error codes of the map service (range 100-199).
pub mod codes {
    /// The tour file (or a reload of the map) failed to load.
    pub const BAD_FILE: u32 = 101;
    /// A request field is missing or out of range.
    pub const BAD_REQUEST: u32 = 102;
    /// The service is configured not to accept change requests.
    pub const REFUSED: u32 = 103;
    /// The grid asked for would be too large.
    pub const GRID_TOO_LARGE: u32 = 104;
}

/// Largest grid a request may ask for (cells).
pub const MAX_GRID_CELLS: usize = 16_000_000;

pub(crate) fn error(code: u32, reason: impl Into<String>) -> Option<pc::Error> {
    Some(pc::Error {
        code,
        reason: reason.into(),
    })
}

pub(crate) fn pt(p: &Point) -> pc::Point2 {
    pc::Point2 { x_m: p.x, y_m: p.y }
}

pub(crate) fn polygon(points: &[Point], id: &str) -> pc::Polygon {
    pc::Polygon {
        points: points.iter().map(pt).collect(),
        id: id.to_string(),
    }
}

pub(crate) fn kind(k: ObstacleKind) -> pm::ObstacleKind {
    match k {
        ObstacleKind::Static => pm::ObstacleKind::Static,
        ObstacleKind::Exhibit => pm::ObstacleKind::Exhibit,
        ObstacleKind::Local => pm::ObstacleKind::Local,
    }
}

/// The map's info message.
pub fn info(state: &MapState) -> pm::MapInfo {
    pm::MapInfo {
        id: state.map.id.clone(),
        width_m: state.map.width_m,
        height_m: state.map.height_m,
        wall_m: state.map.wall_m,
        source_path: state.map.source_path.clone(),
        version: state.version,
    }
}

/// The safety state message.
pub fn safety_state(state: &MapState, clamped: bool) -> pm::SafetyState {
    let s = &state.safety;
    pm::SafetyState {
        global_safety_m: s.global_m,
        local_safety_m: s.local_m,
        default_global_safety_m: s.default_global_m,
        default_local_safety_m: s.default_local_m,
        min_safety_m: s.min_m,
        robot_radius_m: s.robot_radius_m,
        clamped,
        error: None,
    }
}

pub(crate) fn obstacles_reply(state: &MapState, req: &pm::ObstaclesRequest) -> pm::ObstaclesReply {
    let mut obstacles: Vec<pm::Obstacle> = state
        .map
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| pm::Obstacle {
            polygon: Some(polygon(&o.points, &o.id)),
            kind: kind(o.kind) as i32,
            glass: state.features.is_glass(i),
        })
        .collect();
    if req.include_local {
        for c in state.locals.circles() {
            let outline = guia_map::geom::circumscribed_polygon(
                &c.center,
                c.radius_m,
                guia_map::inflate::CIRCLE_SIDES,
            );
            obstacles.push(pm::Obstacle {
                polygon: Some(polygon(&outline, "")),
                kind: pm::ObstacleKind::Local as i32,
                glass: false,
            });
        }
    }
    pm::ObstaclesReply {
        info: Some(info(state)),
        obstacles,
        error: None,
        beacons: state.features.beacons.iter().map(beacon).collect(),
    }
}

pub(crate) fn beacon(b: &Beacon) -> pm::Beacon {
    pm::Beacon {
        id: b.id.clone(),
        position: Some(pt(&b.position)),
    }
}

pub(crate) fn inflated_reply(state: &MapState, req: &pm::InflatedRequest) -> pm::InflatedReply {
    let bad = |why: String| pm::InflatedReply {
        info: Some(info(state)),
        error: error(codes::BAD_REQUEST, why),
        safety: Some(safety_state(state, false)),
        ..Default::default()
    };
    if !(req.radius_m.is_finite() && req.radius_m >= 0.0) {
        return bad(format!(
            "radius_m = {} must be >= 0 (0: the configured radius)",
            req.radius_m
        ));
    }
    if !(req.safety_m.is_finite() && req.safety_m >= 0.0) {
        return bad(format!(
            "safety_m = {} must be >= 0 (0: the current global safety)",
            req.safety_m
        ));
    }
    let inf: Inflation = state.inflated(req.radius_m, req.safety_m, req.include_local);
    pm::InflatedReply {
        info: Some(info(state)),
        radius_m: inf.radius_m,
        safety_m: inf.safety_m,
        polygons: inf
            .polygons
            .iter()
            .map(|p| polygon(&p.points, &p.id))
            .collect(),
        free_bounds: Some(polygon(&inf.bounds_polygon(), "")),
        error: None,
        safety: Some(safety_state(state, false)),
    }
}

pub(crate) fn grid_msg(g: &Grid, stamp_s: f64) -> pm::Grid {
    pm::Grid {
        origin_x_m: g.origin.x,
        origin_y_m: g.origin.y,
        cell_m: g.cell_m,
        width: g.width as u32,
        height: g.height as u32,
        cells: g.cells.iter().map(|c| *c as u8).collect(),
        stamp_s,
        frame: "map".into(),
    }
}

pub(crate) fn grid_reply(
    state: &mut MapState,
    req: &pm::GridRequest,
    stamp_s: f64,
) -> pm::GridReply {
    let fail = |state: &MapState, code: u32, why: String| pm::GridReply {
        info: Some(info(state)),
        grid: None,
        error: error(code, why),
    };
    let cell = if req.cell_m > 0.0 {
        req.cell_m
    } else {
        state.config.cell_m
    };
    if !(cell.is_finite() && cell >= 0.005) {
        return fail(
            state,
            codes::BAD_REQUEST,
            format!(
                "cell_m = {} must be >= 0.005 (0: the configured cell)",
                req.cell_m
            ),
        );
    }
    let window = if req.whole {
        None
    } else {
        let Some(c) = req.center.as_ref() else {
            return fail(
                state,
                codes::BAD_REQUEST,
                "a window needs `center` (or set `whole`)".into(),
            );
        };
        if !(req.half_size_m.is_finite() && req.half_size_m > 0.0) {
            return fail(
                state,
                codes::BAD_REQUEST,
                format!("half_size_m = {} must be > 0", req.half_size_m),
            );
        }
        Some((Point::new(c.x_m, c.y_m), req.half_size_m))
    };
    let (w, h) = match window {
        None => (state.map.width_m / cell, state.map.height_m / cell),
        Some((_, half)) => (2.0 * half / cell + 1.0, 2.0 * half / cell + 1.0),
    };
    if w * h > MAX_GRID_CELLS as f64 {
        return fail(
            state,
            codes::GRID_TOO_LARGE,
            format!(
                "{:.0} x {:.0} cells is over the limit of {MAX_GRID_CELLS}",
                w.ceil(),
                h.ceil()
            ),
        );
    }
    let g = state.grid(cell, window);
    pm::GridReply {
        info: Some(info(state)),
        grid: Some(grid_msg(&g, stamp_s)),
        error: None,
    }
}

pub(crate) fn tour_reply(state: &MapState, req: &pm::TourRequest) -> pm::TourReply {
    let path = (!req.path.is_empty()).then(|| PathBuf::from(&req.path));
    match state.tour(path.as_deref()) {
        Ok(loaded) => {
            for w in &loaded.warnings {
                tracing::warn!("{w}");
            }
            let t = loaded.value;
            pm::TourReply {
                tour: Some(pm::Tour {
                    id: t.id,
                    goals: t
                        .goals
                        .iter()
                        .map(|g| pm::TourGoal {
                            id: g.id.clone(),
                            position: Some(pt(&g.position)),
                            sound_id: g.sound_id.clone(),
                            kind: g.kind.clone(),
                            action_time_s: g.action_time_s,
                            leave_time_s: g.leave_time_s,
                        })
                        .collect(),
                    source_path: t.source_path,
                }),
                error: None,
            }
        }
        Err(e) => {
            tracing::error!("tour: {e}");
            pm::TourReply {
                tour: None,
                error: error(codes::BAD_FILE, e.to_string()),
            }
        }
    }
}

/// Decodes a safety request (unspecified enums are errors naming the field).
pub fn safety_request(req: &pm::SafetyRequest) -> Result<(Scope, Change), String> {
    let scope = match pm::SafetyScope::try_from(req.scope) {
        Ok(pm::SafetyScope::Global) => Scope::Global,
        Ok(pm::SafetyScope::Local) => Scope::Local,
        _ => return Err(format!("scope = {}: must be GLOBAL or LOCAL", req.scope)),
    };
    let change = match pm::SafetyChange::try_from(req.change) {
        Ok(pm::SafetyChange::Reduce) => Change::Reduce(req.percent),
        Ok(pm::SafetyChange::Increase) => Change::Increase(req.percent),
        Ok(pm::SafetyChange::Restore) => Change::Restore,
        _ => {
            return Err(format!(
                "change = {}: must be REDUCE, INCREASE or RESTORE",
                req.change
            ))
        }
    };
    Ok((scope, change))
}
