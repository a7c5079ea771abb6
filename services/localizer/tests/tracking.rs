//! Seeded runs of the filter in the synthetic hall: tracking over a long
//! drive, with visitors, kidnapping, global localization, beacons alone.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use guia_localizer::{Localizer, Mode, Params, Pose};
use support::sim::{quantile, Realism, Sim, World};

const DT_S: f64 = 0.05; // odometry at 20 Hz, scans every other step (10 Hz)

struct TourStats {
    errors: Vec<f64>,
    odom_error_max_m: f64,
    skipped: u64,
    travelled_m: f64,
    modes: Vec<Mode>,
}

/// Drives `distance_m` of the hall's loop, filter started at the true pose.
fn tour(seed: u64, realism: Realism, distance_m: f64) -> TourStats {
    let world = World::hall();
    let start = Pose::new(1.2, 1.2, 0.0);
    let mut sim = Sim::new(world.clone(), start, World::hall_loop(), realism, seed);
    let mut loc = Localizer::new(&world.map, Params::default(), seed).unwrap();
    loc.predict(sim.odom);
    loc.init_pose(start, 0.05, 0.05);
    let mut stats = TourStats {
        errors: Vec::new(),
        odom_error_max_m: 0.0,
        skipped: 0,
        travelled_m: 0.0,
        modes: Vec::new(),
    };
    // The map pose odometry alone would give.
    let map_from_odom0 = start.compose(&sim.odom.inverse());
    let mut k = 0u64;
    while sim.travelled_m < distance_m {
        sim.step(DT_S, true);
        k += 1;
        if k % 2 == 0 {
            let beams = sim.scan();
            let rep = loc.update_ranges(sim.odom, &beams, sim.t_s);
            stats.skipped += rep.skipped_beams as u64;
            if let Some((m, why)) = rep.mode_changed {
                eprintln!("seed {seed} t {:.1}: {m:?} {why}", sim.t_s);
            }
            let est = loc.estimate();
            stats.errors.push(est.pose.distance(&sim.truth));
            stats.modes.push(est.mode);
            let dead = map_from_odom0.compose(&sim.odom);
            stats.odom_error_max_m = stats.odom_error_max_m.max(dead.distance(&sim.truth));
        } else {
            loc.predict(sim.odom);
        }
    }
    stats.travelled_m = sim.travelled_m;
    stats
}

fn summary(seed: u64, s: &TourStats) -> (f64, f64) {
    let (p95, max) = (quantile(&s.errors, 0.95), quantile(&s.errors, 1.0));
    eprintln!(
        "seed {seed}: {:.0} m, error p50 {:.3} p95 {:.3} max {:.3} m, odometry alone {:.2} m, skipped {}, not tracking {}",
        s.travelled_m,
        quantile(&s.errors, 0.5),
        p95,
        max,
        s.odom_error_max_m,
        s.skipped,
        s.modes.iter().filter(|m| **m != Mode::Tracking).count()
    );
    (p95, max)
}

#[test]
fn tracking_holds_over_a_long_drive() {
    for seed in [1, 2, 3] {
        let s = tour(seed, Realism::default(), 100.0);
        let (p95, max) = summary(seed, &s);
        assert!(
            s.odom_error_max_m > 0.5,
            "odometry alone should drift past 0.5 m, drifted {}",
            s.odom_error_max_m
        );
        assert!(p95 < 0.05, "seed {seed}: p95 {p95}");
        assert!(max < 0.15, "seed {seed}: max {max}");
        assert!(
            s.modes.iter().all(|m| *m == Mode::Tracking),
            "seed {seed}: left Tracking"
        );
    }
}
