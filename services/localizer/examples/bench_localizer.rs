//! Localizer benchmark: the time of one full filter update (predict + range
//! update + resample) against the 16-beam ring at 200, 500 and 2000
//! particles on a museum-sized map (20 x 15 m, 30 rotated cases), median and
//! p99 over a few hundred updates, against a baseline measured in the same
//! run: the same beam model with expected ranges by fixed-step marching on
//! the occupancy grid instead of sphere tracing on the distance field.
//!
//! A table on stderr, one line of JSON on stdout.
//!
//! ```text
//! cargo run --release -q -p guia-localizer --example bench_localizer -- --json
//!     [--updates N] [--no-baseline] [--replay FILE] [--write-replay FILE [--seconds S]]
//! ```
//!
//! `--replay FILE` replays a recorded tour (the format of
//! `tests/support/replay.rs`) and adds `pose_error_p95_m` and
//! `pose_error_max_m`; `--write-replay FILE` first writes one from the
//! simulator (a tour of the museum with two visitors).

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../tests/support/mod.rs"]
mod support;

use guia_localizer::{Localizer, Params, Pose, RayCast};
use serde_json::{json, Map, Value};
use std::path::PathBuf;
use std::time::Instant;
use support::sim::{quantile, random_route, Realism, Sim, World};

struct Args {
    json: bool,
    no_baseline: bool,
    updates: usize,
    replay: Option<PathBuf>,
    write_replay: Option<PathBuf>,
    seconds: f64,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        json: false,
        no_baseline: false,
        updates: 300,
        replay: None,
        write_replay: None,
        seconds: 120.0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match arg.as_str() {
            "--json" => a.json = true,
            "--no-baseline" => a.no_baseline = true,
            "--updates" => {
                a.updates = value("--updates")?
                    .parse()
                    .map_err(|e| format!("--updates: {e}"))?
            }
            "--replay" => a.replay = Some(value("--replay")?.into()),
            "--write-replay" => a.write_replay = Some(value("--write-replay")?.into()),
            "--seconds" => {
                a.seconds = value("--seconds")?
                    .parse()
                    .map_err(|e| format!("--seconds: {e}"))?
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(a)
}

fn museum_sim(world: &World, seed: u64) -> Sim {
    let route = random_route(world, 40, 0.45, seed);
    let start = Pose::new(route[0][0], route[0][1], 0.0);
    let mut sim = Sim::new(
        world.clone(),
        start,
        route,
        Realism {
            visitors: 2,
            ..Realism::default()
        },
        seed,
    );
    sim.next_wp = 1;
    sim
}

/// Wall times of one run's updates, milliseconds, and its tracking error
/// p95.
struct Timing {
    wall: Vec<f64>,
    error_p95_m: f64,
}

/// Times `updates` full updates at a fixed particle count.
fn time_updates(world: &World, particles: usize, cast: RayCast, updates: usize) -> Timing {
    let params = Params {
        min_particles: particles,
        max_particles: particles,
        max_particles_global: particles,
        global_particles: particles,
        init_particles: particles,
        // Every scan is a full update with a resampling.
        update_min_d_m: 0.0,
        update_min_a_rad: 0.0,
        resample_ess_fraction: 1.0,
        ray_cast: cast,
        ..Params::default()
    };
    let mut sim = museum_sim(world, 5);
    let mut loc = Localizer::new(&world.map, params, 1).expect("params");
    loc.predict(sim.odom);
    loc.init_pose(sim.truth, 0.05, 0.05);
    let mut times = Vec::with_capacity(updates);
    let mut errors = Vec::new();
    let warmup = 20;
    for i in 0..updates + warmup {
        sim.step(0.05, true);
        sim.step(0.05, true);
        let beams = sim.scan();
        let odom = sim.odom;
        let t0 = Instant::now();
        loc.predict(odom);
        loc.update_ranges(odom, &beams, sim.t_s);
        let dt = t0.elapsed().as_secs_f64() * 1e3;
        if i >= warmup {
            times.push(dt);
            errors.push(loc.estimate().pose.distance(&sim.truth));
        }
    }
    Timing {
        wall: times,
        error_p95_m: quantile(&errors, 0.95),
    }
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("bench_localizer: {e}");
            std::process::exit(2);
        }
    };
    let world = World::museum(30, 7);
    let mut out = Map::new();
    eprintln!("one full update (predict + 16-beam range update + resample), {} updates, museum 20 x 15 m, 30 cases", args.updates);
    eprintln!(
        "{:>9} | {:>8} {:>8} {:>8} | {:>8} {:>8} {:>8} | {:>7} | {:>9}",
        "particles",
        "p50 ms",
        "p99 ms",
        "min ms",
        "march50",
        "march99",
        "min ms",
        "speedup",
        "err p95 m"
    );
    for n in [200usize, 500, 2000] {
        let t = time_updates(&world, n, RayCast::SphereTrace, args.updates);
        let b = if args.no_baseline {
            Timing {
                wall: vec![f64::NAN],
                error_p95_m: f64::NAN,
            }
        } else {
            time_updates(&world, n, RayCast::GridMarch, args.updates)
        };
        let (p50, p99, b50, b99) = (
            quantile(&t.wall, 0.5),
            quantile(&t.wall, 0.99),
            quantile(&b.wall, 0.5),
            quantile(&b.wall, 0.99),
        );
        let (c50, bc50) = (quantile(&t.wall, 0.0), quantile(&b.wall, 0.0));
        eprintln!(
            "{n:>9} | {p50:>8.3} {p99:>8.3} {c50:>8.3} | {b50:>8.3} {b99:>8.3} {bc50:>8.3} | {:>6.1}x | {:>9.3}",
            b50 / p50,
            t.error_p95_m
        );
        out.insert(format!("update_ms_p50_{n}"), json!(round(p50)));
        out.insert(format!("update_ms_p99_{n}"), json!(round(p99)));
        out.insert(format!("update_ms_min_{n}"), json!(round(c50)));
        out.insert(format!("baseline_ms_p50_{n}"), json!(round(b50)));
        out.insert(format!("baseline_ms_p99_{n}"), json!(round(b99)));
        out.insert(format!("baseline_ms_min_{n}"), json!(round(bc50)));
        out.insert(format!("speedup_{n}"), json!(round(b50 / p50)));
        out.insert(
            format!("tracking_error_p95_m_{n}"),
            json!(round(t.error_p95_m)),
        );
    }
    out.insert("load_average_1m".into(), json!(load_average()));
    if let Some(path) = &args.write_replay {
        let mut sim = museum_sim(&world, 11);
        if let Err(e) = support::replay::write_recording(&mut sim, args.seconds, path) {
            eprintln!("bench_localizer: {}: {e}", path.display());
            std::process::exit(1);
        }
        eprintln!(
            "wrote {} s of a museum tour to {}",
            args.seconds,
            path.display()
        );
    }
    if let Some(path) = &args.replay {
        match support::replay::replay(path, Params::default(), 1) {
            Ok(r) => {
                eprintln!(
                    "replay {}: {} scans, pose error p95 {:.3} m, max {:.3} m, {} scans not tracking",
                    path.display(),
                    r.scans,
                    r.pose_error_p95_m,
                    r.pose_error_max_m,
                    r.not_tracking_scans
                );
                out.insert("replay_scans".into(), json!(r.scans));
                out.insert("pose_error_p95_m".into(), json!(round(r.pose_error_p95_m)));
                out.insert("pose_error_max_m".into(), json!(round(r.pose_error_max_m)));
                out.insert(
                    "replay_not_tracking_scans".into(),
                    json!(r.not_tracking_scans),
                );
            }
            Err(e) => {
                eprintln!("bench_localizer: replay {e}");
                std::process::exit(1);
            }
        }
    }
    if args.json {
        println!("{}", Value::Object(out));
    }
}

/// The machine's 1-minute load average, to read the timings against.
fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn round(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}
