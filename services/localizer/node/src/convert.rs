//! Conversions between the protobuf messages and the filter's plain types,
//! validated once at the boundary: errors name the message and the field.

use guia_localizer::{BeaconReading, Beam, Estimate, MapGeometry, Mode, Particle, Pose};
use guia_proto::base::v1 as base;
use guia_proto::common::v1 as common;
use guia_proto::localizer::v1 as loc;
use guia_proto::map::v1 as map;
use std::collections::HashMap;

pub const MAP: &str = "map";
pub const ODOM: &str = "odom";

/// The map as the range ring sees it, and the beacons it declares.
#[derive(Debug)]
pub struct SensedMap {
    pub geometry: MapGeometry,
    pub beacons: HashMap<String, [f64; 2]>,
    /// Obstacles left out because the sensors do not see them (glass).
    pub glass: usize,
    pub version: u64,
}

/// `map.v1.ObstaclesReply` -> the walls and the obstacles the sensors see
/// (glass only with `see_glass`: the simulator's perfect world).
pub fn sensed_map(reply: &map::ObstaclesReply, see_glass: bool) -> Result<SensedMap, String> {
    if let Some(e) = reply.error.as_ref().filter(|e| e.code != 0) {
        return Err(format!(
            "map/obstacles answered error {}: {}",
            e.code, e.reason
        ));
    }
    let info = reply
        .info
        .as_ref()
        .ok_or("ObstaclesReply.info is missing")?;
    let mut polygons = Vec::new();
    let mut glass = 0;
    for (i, o) in reply.obstacles.iter().enumerate() {
        if o.kind() == map::ObstacleKind::Local {
            continue;
        }
        if o.glass && !see_glass {
            glass += 1;
            continue;
        }
        let poly = o
            .polygon
            .as_ref()
            .ok_or_else(|| format!("ObstaclesReply.obstacles[{i}].polygon is missing"))?;
        let mut vertices = Vec::with_capacity(poly.points.len());
        for (j, p) in poly.points.iter().enumerate() {
            if !(p.x_m.is_finite() && p.y_m.is_finite()) {
                return Err(format!(
                    "ObstaclesReply.obstacles[{i}].polygon.points[{j}] is not finite"
                ));
            }
            vertices.push([p.x_m, p.y_m]);
        }
        polygons.push(vertices);
    }
    let mut beacons = HashMap::new();
    for (i, b) in reply.beacons.iter().enumerate() {
        let p = b
            .position
            .as_ref()
            .ok_or_else(|| format!("ObstaclesReply.beacons[{i}].position is missing"))?;
        if !(p.x_m.is_finite() && p.y_m.is_finite()) || b.id.is_empty() {
            return Err(format!(
                "ObstaclesReply.beacons[{i}] needs an id and a finite position"
            ));
        }
        beacons.insert(b.id.clone(), [p.x_m, p.y_m]);
    }
    Ok(SensedMap {
        geometry: MapGeometry {
            width_m: info.width_m,
            height_m: info.height_m,
            wall_m: info.wall_m,
            polygons,
        },
        beacons,
        glass,
        version: info.version,
    })
}

/// A pose of the given frame (an empty frame is taken as that frame).
pub fn pose(p: &common::Pose2D, frame: &str, what: &str) -> Result<Pose, String> {
    if !(p.frame.is_empty() || p.frame == frame) {
        return Err(format!("{what}.frame is {:?}; must be {frame:?}", p.frame));
    }
    let out = Pose::new(p.x_m, p.y_m, p.yaw_rad);
    if out.is_finite() {
        Ok(out)
    } else {
        Err(format!(
            "{what}: ({}, {}, {}) is not finite",
            p.x_m, p.y_m, p.yaw_rad
        ))
    }
}

pub fn pose2d(p: &Pose, frame: &str, stamp_s: f64) -> common::Pose2D {
    common::Pose2D {
        x_m: p.x,
        y_m: p.y,
        yaw_rad: p.yaw,
        stamp_s,
        frame: frame.into(),
    }
}

/// `base.v1.RangeScan` -> the odometry pose it was taken at and its beams
/// (each measured from the rim, `robot_radius_m` out along its bearing).
pub fn scan(msg: &base::RangeScan, robot_radius_m: f64) -> Result<(Pose, Vec<Beam>), String> {
    let at = msg.pose.as_ref().ok_or("RangeScan.pose is missing")?;
    let odom = pose(at, ODOM, "RangeScan.pose")?;
    let beams = msg
        .readings
        .iter()
        .map(|r| Beam {
            bearing_rad: r.bearing_rad,
            mount_m: robot_radius_m,
            range_m: if r.hit { r.range_m } else { r.max_range_m },
            max_range_m: r.max_range_m,
            hit: r.hit,
        })
        .collect();
    Ok((odom, beams))
}

/// `base.v1.BeaconRanges` -> readings of the beacons the map declares; the
/// ids it does not know are returned apart, to be reported.
pub fn beacons(
    msg: &base::BeaconRanges,
    known: &HashMap<String, [f64; 2]>,
) -> Result<(Pose, Vec<BeaconReading>, Vec<String>), String> {
    let at = msg.odom.as_ref().ok_or("BeaconRanges.odom is missing")?;
    let odom = pose(at, ODOM, "BeaconRanges.odom")?;
    let mut readings = Vec::new();
    let mut unknown = Vec::new();
    for r in &msg.ranges {
        match known.get(&r.id) {
            Some(position) => readings.push(BeaconReading {
                position: *position,
                range_m: r.range_m,
            }),
            None => unknown.push(r.id.clone()),
        }
    }
    Ok((odom, readings, unknown))
}

pub fn mode(m: Mode) -> loc::LocalizerMode {
    match m {
        Mode::Tracking => loc::LocalizerMode::Tracking,
        Mode::Lost => loc::LocalizerMode::Lost,
        Mode::Relocalizing => loc::LocalizerMode::Relocalizing,
    }
}

pub fn localized(
    estimate: &Estimate,
    mode: loc::LocalizerMode,
    odom: &Pose,
    stamp_s: f64,
) -> loc::LocalizedPose {
    loc::LocalizedPose {
        pose: Some(pose2d(&estimate.pose, MAP, stamp_s)),
        covariance: estimate.covariance.to_vec(),
        odom: Some(pose2d(odom, ODOM, stamp_s)),
        mode: mode as i32,
        stamp_s,
    }
}

/// At most `max` particles for the viewer, evenly through the set (their
/// weights kept, so the picture stays the filter's).
pub fn particles(all: &[Particle], max: usize, stamp_s: f64) -> loc::Particles {
    let step = all.len().div_ceil(max.max(1)).max(1);
    let picked: Vec<&Particle> = all.iter().step_by(step).collect();
    loc::Particles {
        x_m: picked.iter().map(|p| p.pose.x as f32).collect(),
        y_m: picked.iter().map(|p| p.pose.y as f32).collect(),
        yaw_rad: picked.iter().map(|p| p.pose.yaw as f32).collect(),
        weight: picked.iter().map(|p| p.weight as f32).collect(),
        stamp_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: f64, y: f64) -> common::Polygon {
        common::Polygon {
            points: [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
                .iter()
                .map(|(dx, dy)| common::Point2 {
                    x_m: x + dx,
                    y_m: y + dy,
                })
                .collect(),
            id: String::new(),
        }
    }

    #[test]
    fn glass_and_local_obstacles_are_not_what_the_ring_sees() {
        let obstacle = |x, kind: map::ObstacleKind, glass| map::Obstacle {
            polygon: Some(square(x, 1.0)),
            kind: kind as i32,
            glass,
        };
        let reply = map::ObstaclesReply {
            info: Some(map::MapInfo {
                width_m: 8.0,
                height_m: 5.0,
                wall_m: 0.2,
                version: 3,
                ..Default::default()
            }),
            obstacles: vec![
                obstacle(1.0, map::ObstacleKind::Static, false),
                obstacle(3.0, map::ObstacleKind::Exhibit, true),
                obstacle(5.0, map::ObstacleKind::Local, false),
            ],
            error: None,
            beacons: vec![map::Beacon {
                id: "b1".into(),
                position: Some(common::Point2 { x_m: 0.3, y_m: 0.3 }),
            }],
        };
        let m = sensed_map(&reply, false).unwrap();
        assert_eq!((m.geometry.polygons.len(), m.glass, m.version), (1, 1, 3));
        assert_eq!(sensed_map(&reply, true).unwrap().geometry.polygons.len(), 2);
        assert_eq!(m.beacons["b1"], [0.3, 0.3]);
        let refused = map::ObstaclesReply {
            error: Some(common::Error {
                code: 101,
                reason: "no map loaded".into(),
            }),
            ..reply
        };
        assert!(sensed_map(&refused, false)
            .unwrap_err()
            .contains("no map loaded"));
    }

    #[test]
    fn a_scan_in_the_wrong_frame_or_without_a_pose_is_refused() {
        let mut msg = base::RangeScan {
            readings: vec![base::RangeReading {
                range_m: 0.7,
                max_range_m: 2.0,
                bearing_rad: 0.5,
                hit: false,
                ..Default::default()
            }],
            pose: None,
            stamp_s: 1.0,
        };
        assert_eq!(scan(&msg, 0.2).unwrap_err(), "RangeScan.pose is missing");
        msg.pose = Some(pose2d(&Pose::new(1.0, 2.0, 0.0), MAP, 1.0));
        assert!(scan(&msg, 0.2).unwrap_err().contains("must be \"odom\""));
        msg.pose = Some(pose2d(&Pose::new(1.0, 2.0, 0.0), ODOM, 1.0));
        let (_, beams) = scan(&msg, 0.2).unwrap();
        // No echo: the range is the max, whatever the sensor put there.
        assert_eq!(
            (beams[0].range_m, beams[0].mount_m, beams[0].hit),
            (2.0, 0.2, false)
        );
    }

    #[test]
    fn unknown_beacons_are_set_apart() {
        let known = HashMap::from([("b1".to_string(), [1.0, 1.0])]);
        let msg = base::BeaconRanges {
            ranges: vec![
                base::BeaconRange {
                    id: "b1".into(),
                    range_m: 2.0,
                },
                base::BeaconRange {
                    id: "zz".into(),
                    range_m: 3.0,
                },
            ],
            odom: Some(pose2d(&Pose::new(0.0, 0.0, 0.0), ODOM, 0.0)),
            stamp_s: 0.0,
        };
        let (_, readings, unknown) = beacons(&msg, &known).unwrap();
        assert_eq!((readings.len(), unknown), (1, vec!["zz".to_string()]));
    }
}
