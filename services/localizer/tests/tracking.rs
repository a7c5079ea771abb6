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
            if std::env::var("LOC_DEBUG").is_ok() && k % 20 == 0 {
                eprintln!(
                    "  t {:.1} match {:.2} used {} skipped {}",
                    sim.t_s, rep.match_score, rep.used_beams, rep.skipped_beams
                );
            }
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

#[test]
fn visitors_are_skipped_and_tracking_holds() {
    for seed in [4, 5] {
        let realism = Realism {
            visitors: 2,
            ..Realism::default()
        };
        let s = tour(seed, realism, 60.0);
        let (p95, max) = summary(seed, &s);
        assert!(
            s.skipped > 20,
            "seed {seed}: only {} beams skipped",
            s.skipped
        );
        assert!(p95 < 0.06, "seed {seed}: p95 {p95}");
        assert!(max < 0.15, "seed {seed}: max {max}");
    }
}

/// Result of one kidnapping: seconds to leave Tracking, seconds to be
/// tracking again, final error.
#[derive(Debug)]
struct Kidnap {
    detected_s: Option<f64>,
    recovered_s: Option<f64>,
    error_m: f64,
}

fn kidnap(seed: u64) -> Kidnap {
    let world = World::hall();
    let start = Pose::new(1.2, 1.2, 0.0);
    let mut sim = Sim::new(
        world.clone(),
        start,
        World::hall_loop(),
        Realism::default(),
        seed,
    );
    let mut loc = Localizer::new(&world.map, Params::default(), seed).unwrap();
    loc.predict(sim.odom);
    loc.init_pose(start, 0.05, 0.05);
    let mut k = 0u64;
    // Track for a while, at a seed-dependent place on the loop.
    let drive_m = 8.0 + 2.5 * seed as f64;
    while sim.travelled_m < drive_m {
        sim.step(DT_S, true);
        k += 1;
        if k % 2 == 0 {
            let beams = sim.scan();
            loc.update_ranges(sim.odom, &beams, sim.t_s);
        } else {
            loc.predict(sim.odom);
        }
    }
    assert_eq!(loc.mode(), Mode::Tracking);
    // Jump 3-5 m to a place with map structure within sensor range (2 m) of
    // most of the ring (at least 6 of the 16 sensors).
    let from = sim.truth;
    let to = loop {
        let p = sim.random_free_pose(0.35);
        let d = p.distance(&from);
        if (3.0..=5.0).contains(&d) && sim.structure_count(&p) >= 6 {
            break p;
        }
    };
    sim.truth = to;
    let t0 = sim.t_s;
    let mut out = Kidnap {
        detected_s: None,
        recovered_s: None,
        error_m: f64::NAN,
    };
    let mut settled = 0;
    for _ in 0..150 {
        sim.step(0.1, false);
        let beams = sim.scan();
        let rep = loc.update_ranges(sim.odom, &beams, sim.t_s);
        if std::env::var("LOC_DEBUG").is_ok() {
            let e = loc.estimate();
            eprintln!("  +{:.1} match {:.2} used {} skipped {} mode {:?} err {:.2} std {:.3} {:.3} {:.3} n {}", sim.t_s - t0, rep.match_score, rep.used_beams, rep.skipped_beams, loc.mode(), e.pose.distance(&sim.truth), e.covariance[0].sqrt(), e.covariance[4].sqrt(), e.covariance[8].sqrt(), loc.particles().len());
        }
        if let Some((m, why)) = &rep.mode_changed {
            eprintln!("seed {seed} +{:.1} s: {m:?} {why}", sim.t_s - t0);
        }
        if out.detected_s.is_none() && loc.mode() != Mode::Tracking {
            out.detected_s = Some(sim.t_s - t0);
        }
        if out.detected_s.is_some() && loc.mode() == Mode::Tracking && out.recovered_s.is_none() {
            out.recovered_s = Some(sim.t_s - t0);
            settled = 0;
        }
        // The error is judged 1 s of scans after the recovery (the filter
        // settles its estimate), within the 15 s.
        if out.recovered_s.is_some() {
            settled += 1;
            if settled > 10 {
                break;
            }
        }
    }
    out.error_m = loc.estimate().pose.distance(&sim.truth);
    if std::env::var("LOC_DEBUG").is_ok() {
        let mut at_est = loc.clone();
        let mut at_truth = loc.clone();
        at_est.init_pose(loc.estimate().pose, 0.0, 0.0);
        at_truth.init_pose(sim.truth, 0.0, 0.0);
        let (mut a, mut b) = (0.0, 0.0);
        for _ in 0..20 {
            let beams = sim.scan();
            a += at_est.update_ranges(sim.odom, &beams, sim.t_s).match_score / 20.0;
            b += at_truth
                .update_ranges(sim.odom, &beams, sim.t_s)
                .match_score
                / 20.0;
        }
        eprintln!("seed {seed}: match at the estimate {a:.2}, at the truth {b:.2}");
    }
    eprintln!(
        "seed {seed}: kidnapped {:.1} m to {to:?}: {out:?} est {:?}",
        from.distance(&to),
        loc.estimate().pose
    );
    out
}

#[test]
fn kidnapping_is_detected_and_recovered() {
    // LOC_SEED=7 or LOC_SEED=11-20 to look at other seeds.
    let seeds: Vec<u64> = match std::env::var("LOC_SEED") {
        Ok(s) => match s.split_once('-') {
            Some((a, b)) => (a.parse().unwrap()..=b.parse().unwrap()).collect(),
            None => vec![s.parse().unwrap()],
        },
        Err(_) => (1..=10).collect(),
    };
    let results: Vec<Kidnap> = seeds.into_iter().map(kidnap).collect();
    let ok = results
        .iter()
        .filter(|r| r.detected_s.is_some() && r.recovered_s.is_some() && r.error_m < 0.15)
        .count();
    eprintln!("kidnap: {ok} of {} recovered", results.len());
    assert!(
        results.iter().all(|r| r.detected_s.is_some()),
        "{results:?}"
    );
    assert!(ok >= 9, "{ok} of 10 recovered: {results:?}");
}

#[test]
fn open_floor_with_few_echoes_is_not_lost() {
    // 20 x 20 m, one case in a corner: in the middle every beam but a
    // visitor's is "no echo".
    let map = guia_localizer::MapGeometry {
        width_m: 20.0,
        height_m: 20.0,
        wall_m: 0.2,
        polygons: vec![support::sim::rect(2.0, 2.0, 1.0, 0.5, 0.3)],
    };
    let world = World::new(map);
    let route = vec![[8.0, 8.0], [12.0, 8.0], [12.0, 12.0], [8.0, 12.0]];
    // A visitor's beams are skipped, and with fewer than judge_min_beams
    // informative beams left the scan is not judged.
    for seed in [41, 42, 43] {
        let start = Pose::new(8.0, 8.0, 0.0);
        let realism = Realism {
            visitors: 2,
            ..Realism::default()
        };
        let mut sim = Sim::new(world.clone(), start, route.clone(), realism, seed);
        let mut loc = Localizer::new(&world.map, Params::default(), seed).unwrap();
        loc.predict(sim.odom);
        loc.init_pose(start, 0.02, 0.02);
        let mut k = 0u64;
        while sim.t_s < 60.0 {
            sim.step(DT_S, true);
            k += 1;
            if k % 2 == 0 {
                let beams = sim.scan();
                let rep = loc.update_ranges(sim.odom, &beams, sim.t_s);
                if let Some((m, why)) = rep.mode_changed {
                    assert_eq!(m, Mode::Tracking, "seed {seed} t {:.1}: {why}", sim.t_s);
                }
            } else {
                loc.predict(sim.odom);
            }
        }
        let err = loc.estimate().pose.distance(&sim.truth);
        eprintln!("open floor seed {seed}: still tracking, error {err:.2} m (odometry only)");
        assert_eq!(loc.mode(), Mode::Tracking);
    }
}

/// A standing robot, tracking in the hall, and `crowd` visitors standing
/// about it at 0.5-0.9 m (a ring of people at an exhibit): 60 s of scans.
fn crowd_about_a_standing_robot(seed: u64, crowd: usize) -> Vec<Mode> {
    let (mut sim, mut loc, start) = standing_in_the_hall(seed, Pose::new(3.0, 2.0, 0.3));
    let mut modes = Vec::new();
    for k in 0..600 {
        // The crowd shuffles: new places every 2 s.
        if k % 20 == 0 {
            sim.visitors = (0..crowd)
                .map(|i| {
                    let a = (i as f64 + 0.3 * support::sim::gauss(&mut sim.rng))
                        * std::f64::consts::TAU
                        / crowd as f64;
                    let r = 0.7 + 0.2 * support::sim::gauss(&mut sim.rng).clamp(-1.0, 1.0);
                    let pos = [start.x + r * a.cos(), start.y + r * a.sin()];
                    support::sim::Visitor { pos, goal: pos }
                })
                .collect();
        }
        sim.t_s += 0.1;
        let beams = sim.scan();
        loc.update_ranges(sim.odom, &beams, sim.t_s);
        modes.push(loc.mode());
    }
    modes
}

#[test]
fn a_crowd_pressing_on_a_standing_robot_does_not_make_it_lost() {
    // Every echo a visitor makes is nearer than the map: none of them is
    // evidence of being lost, however many (RHINO's distance filter).
    for (seed, crowd) in [(1, 3), (2, 5), (3, 8)] {
        let modes = crowd_about_a_standing_robot(seed, crowd);
        assert!(
            modes.iter().all(|&m| m == Mode::Tracking),
            "seed {seed}, {crowd} visitors: {:?}",
            modes.iter().position(|&m| m != Mode::Tracking)
        );
    }
}

/// A robot standing in the hall at `start`, tracking after 2 s of scans.
fn standing_in_the_hall(seed: u64, start: Pose) -> (Sim, Localizer, Pose) {
    let world = World::hall();
    let mut sim = Sim::new(world.clone(), start, vec![], Realism::default(), seed);
    let mut loc = Localizer::new(&world.map, Params::default(), seed).unwrap();
    loc.predict(sim.odom);
    loc.init_pose(start, 0.05, 0.05);
    for _ in 0..20 {
        sim.t_s += 0.1;
        let beams = sim.scan();
        loc.update_ranges(sim.odom, &beams, sim.t_s);
    }
    (sim, loc, start)
}

#[test]
fn one_bad_scan_then_silence_is_judged_in_time() {
    // A still robot in a quiet world gets a scan only on change: carried
    // away, it sees one scan of the new place, and then nothing new. The
    // held score, judged on `tick`, makes it lost within a few seconds.
    let (mut sim, mut loc, start) = standing_in_the_hall(3, Pose::new(1.2, 1.2, 0.0));
    assert_eq!(loc.mode(), Mode::Tracking);
    let to = loop {
        let p = sim.random_free_pose(0.35);
        if p.distance(&start) > 3.0 && sim.structure_count(&p) >= 6 {
            break p;
        }
    };
    sim.truth = to;
    let t0 = sim.t_s;
    let beams = sim.scan();
    let first = loc.update_ranges(sim.odom, &beams, t0);
    assert!(first.match_score < 0.35, "{first:?}");
    let mut detected = None;
    for k in 1..=100 {
        let now = t0 + 0.05 * k as f64;
        if let Some((mode, why)) = loc.tick(now) {
            eprintln!("+{:.2} s: {mode:?} {why}", now - t0);
            detected = Some(now - t0);
            break;
        }
    }
    let detected = detected.expect("never judged lost");
    let p = Params::default();
    assert!(detected < p.lost_after_s + 2.0, "{detected} s");
    assert_ne!(loc.mode(), Mode::Tracking);
}

#[test]
fn one_poor_scan_then_silence_is_not_lost() {
    // Standing, a quiet world: one scan that is merely poor (most echoes
    // missed, as the sensors now and then do) and then nothing new for a
    // long time. One scan that only disappoints is not evidence enough.
    let (mut sim, mut loc, _) = standing_in_the_hall(5, Pose::new(1.2, 1.2, 0.0));
    let mut beams = sim.scan();
    for (k, b) in beams.iter_mut().filter(|b| b.hit).enumerate() {
        if k % 4 != 0 {
            b.hit = false;
            b.range_m = b.max_range_m;
        }
    }
    let t0 = sim.t_s + 0.1;
    let poor = loc.update_ranges(sim.odom, &beams, t0);
    let p = Params::default();
    assert!(
        poor.match_score < p.lost_match && poor.match_score > 0.5 * p.lost_match,
        "not a poor scan: {poor:?}"
    );
    for k in 1..=200 {
        assert_eq!(loc.tick(t0 + 0.05 * k as f64), None);
    }
    assert_eq!(loc.mode(), Mode::Tracking);
}
