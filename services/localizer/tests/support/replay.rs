//! The replay format of `examples/bench_localizer.rs --replay`: one JSON
//! object a line. First `{"map":{"width_m","height_m","wall_m","polygons"},
//! "initial":[x,y,yaw]}`, then `{"t":s,"odom":[x,y,yaw],"truth":[x,y,yaw],
//! "beams":[[bearing,mount,range,max,hit01],...]}` (no "beams" on pure
//! odometry lines). Written from the simulator, replayed through the filter.

#![allow(dead_code)]

use super::sim::{quantile, Sim};
use guia_localizer::{Beam, Localizer, MapGeometry, Params, Pose};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::Path;

/// Drives `sim` for `seconds` (odometry at 20 Hz, scans at 10 Hz) and writes
/// the recording to `path`.
pub fn write_recording(sim: &mut Sim, seconds: f64, path: &Path) -> std::io::Result<()> {
    let mut out = BufWriter::new(std::fs::File::create(path)?);
    let m = &sim.world.map;
    let header = json!({
        "map": {"width_m": m.width_m, "height_m": m.height_m, "wall_m": m.wall_m, "polygons": m.polygons},
        "initial": [sim.truth.x, sim.truth.y, sim.truth.yaw],
    });
    writeln!(out, "{header}")?;
    let mut k = 0u64;
    let t_end = sim.t_s + seconds;
    while sim.t_s < t_end {
        let p = |q: &Pose| json!([q.x, q.y, q.yaw]);
        let mut line = json!({"t": sim.t_s, "odom": p(&sim.odom), "truth": p(&sim.truth)});
        if k % 2 == 0 {
            let beams: Vec<Value> = sim
                .scan()
                .iter()
                .map(|b| {
                    json!([
                        b.bearing_rad,
                        b.mount_m,
                        b.range_m,
                        b.max_range_m,
                        u8::from(b.hit)
                    ])
                })
                .collect();
            line["beams"] = Value::Array(beams);
        }
        writeln!(out, "{line}")?;
        sim.step(0.05, true);
        k += 1;
    }
    out.flush()
}

/// What a replay gave.
#[derive(Debug, Clone)]
pub struct ReplayResult {
    pub scans: usize,
    pub pose_error_p95_m: f64,
    pub pose_error_max_m: f64,
    pub not_tracking_scans: usize,
}

fn pose3(v: &Value, line: usize, field: &str) -> Result<Pose, String> {
    let a = v
        .get(field)
        .and_then(Value::as_array)
        .ok_or(format!("line {line}: no {field}"))?;
    let f = |i: usize| {
        a.get(i)
            .and_then(Value::as_f64)
            .ok_or(format!("line {line}: {field}[{i}] is not a number"))
    };
    Ok(Pose::new(f(0)?, f(1)?, f(2)?))
}

fn parse_map(v: &Value) -> Result<MapGeometry, String> {
    let m = v.get("map").ok_or("line 1: no map")?;
    let num = |k: &str| {
        m.get(k)
            .and_then(Value::as_f64)
            .ok_or(format!("line 1: map.{k} missing"))
    };
    let polygons = m
        .get("polygons")
        .and_then(Value::as_array)
        .ok_or("line 1: map.polygons missing")?
        .iter()
        .map(|poly| {
            poly.as_array()
                .map(|vs| {
                    vs.iter()
                        .filter_map(|v| Some([v.get(0)?.as_f64()?, v.get(1)?.as_f64()?]))
                        .collect::<Vec<[f64; 2]>>()
                })
                .ok_or_else(|| "line 1: a polygon is not a list".to_string())
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(MapGeometry {
        width_m: num("width_m")?,
        height_m: num("height_m")?,
        wall_m: num("wall_m")?,
        polygons,
    })
}

/// Replays a recording through a filter with `params`.
pub fn replay(path: &Path, params: Params, seed: u64) -> Result<ReplayResult, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = BufReader::new(file).lines();
    let first = lines
        .next()
        .ok_or("empty file")?
        .map_err(|e| e.to_string())?;
    let head: Value = serde_json::from_str(&first).map_err(|e| format!("line 1: {e}"))?;
    let map = parse_map(&head)?;
    let initial = pose3(&head, 1, "initial")?;
    let mut loc = Localizer::new(&map, params, seed).map_err(|e| e.to_string())?;
    let mut started = false;
    let (mut errors, mut not_tracking) = (Vec::new(), 0usize);
    for (i, line) in lines.enumerate() {
        let n = i + 2;
        let line = line.map_err(|e| e.to_string())?;
        if line.trim().is_empty() {
            continue;
        }
        let v: Value = serde_json::from_str(&line).map_err(|e| format!("line {n}: {e}"))?;
        let odom = pose3(&v, n, "odom")?;
        let truth = pose3(&v, n, "truth")?;
        let t = v
            .get("t")
            .and_then(Value::as_f64)
            .ok_or(format!("line {n}: no t"))?;
        if !started {
            loc.predict(odom);
            loc.init_pose(initial, 0.05, 0.05);
            started = true;
        }
        match v.get("beams").and_then(Value::as_array) {
            Some(beams) => {
                let beams: Vec<Beam> = beams
                    .iter()
                    .filter_map(|b| {
                        Some(Beam {
                            bearing_rad: b.get(0)?.as_f64()?,
                            mount_m: b.get(1)?.as_f64()?,
                            range_m: b.get(2)?.as_f64()?,
                            max_range_m: b.get(3)?.as_f64()?,
                            hit: b.get(4)?.as_f64()? != 0.0,
                        })
                    })
                    .collect();
                loc.update_ranges(odom, &beams, t);
                errors.push(loc.estimate().pose.distance(&truth));
                if loc.mode() != guia_localizer::Mode::Tracking {
                    not_tracking += 1;
                }
            }
            None => loc.predict(odom),
        }
    }
    Ok(ReplayResult {
        scans: errors.len(),
        pose_error_p95_m: quantile(&errors, 0.95),
        pose_error_max_m: quantile(&errors, 1.0),
        not_tracking_scans: not_tracking,
    })
}
