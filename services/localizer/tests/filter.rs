//! Global localization, beacons alone, determinism, bad inputs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use guia_localizer::{
    BeaconReading, Beam, Localizer, LocalizerError, MapGeometry, Mode, Params, Pose,
};
use support::sim::{quantile, Realism, Sim, World};

const DT_S: f64 = 0.05;

#[test]
fn global_localization_converges_while_driving() {
    let mut converged = 0;
    for seed in [21, 22, 23] {
        let world = World::hall();
        let start = Pose::new(1.2, 4.0, -1.5);
        let mut sim = Sim::new(
            world.clone(),
            start,
            World::hall_loop(),
            Realism::default(),
            seed,
        );
        // No pose given: the filter starts lost.
        let mut loc = Localizer::new(&world.map, Params::default(), seed).unwrap();
        assert_eq!(loc.mode(), Mode::Lost);
        let mut tracking_at = None;
        let mut errors_after = Vec::new();
        let mut k = 0u64;
        while sim.t_s < 90.0 {
            sim.step(DT_S, true);
            k += 1;
            if k % 2 == 1 {
                loc.predict(sim.odom);
                continue;
            }
            let beams = sim.scan();
            let rep = loc.update_ranges(sim.odom, &beams, sim.t_s);
            if let Some((m, why)) = rep.mode_changed {
                eprintln!("seed {seed} t {:.1}: {m:?} {why}", sim.t_s);
            }
            if tracking_at.is_none() && loc.mode() == Mode::Tracking {
                tracking_at = Some(sim.t_s);
            }
            if tracking_at.is_some_and(|t| sim.t_s > t + 5.0) {
                errors_after.push(loc.estimate().pose.distance(&sim.truth));
            }
        }
        let max_after = quantile(&errors_after, 1.0);
        eprintln!(
            "seed {seed}: tracking at {tracking_at:?} s, error 5 s later on: max {max_after:.3} m"
        );
        if tracking_at.is_some_and(|t| t < 60.0) && max_after < 0.15 && loc.mode() == Mode::Tracking
        {
            converged += 1;
        }
    }
    assert!(converged >= 2, "{converged} of 3 converged");
}

#[test]
fn beacons_alone_keep_the_error_small() {
    let world = World::hall();
    let beacons = [
        [0.3, 0.3],
        [11.7, 0.3],
        [11.7, 7.7],
        [0.3, 7.7],
        [6.0, 0.3],
        [6.0, 7.7],
        [0.3, 4.0],
        [11.7, 4.0],
    ];
    for seed in [31, 32] {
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
        let mut errors = Vec::new();
        let mut k = 0u64;
        while sim.travelled_m < 60.0 {
            sim.step(DT_S, true);
            k += 1;
            if k % 4 == 0 {
                let readings = sim.beacons(&beacons);
                let rep = loc.update_beacons(sim.odom, &readings, sim.t_s);
                if let Some((m, why)) = rep.mode_changed {
                    eprintln!("seed {seed} t {:.1}: {m:?} {why}", sim.t_s);
                }
                if std::env::var("LOC_DEBUG").is_ok() && k % 40 == 0 {
                    let e = loc.estimate();
                    eprintln!(
                        "  t {:.1} n {} match {:.2} err {:.2} yaw err {:.3} std {:.3} {:.3}",
                        sim.t_s,
                        readings.len(),
                        rep.match_score,
                        e.pose.distance(&sim.truth),
                        e.pose.yaw - sim.truth.yaw,
                        e.covariance[0].sqrt(),
                        e.covariance[8].sqrt()
                    );
                }
                errors.push(loc.estimate().pose.distance(&sim.truth));
            } else {
                loc.predict(sim.odom);
            }
        }
        let (p95, max) = (quantile(&errors, 0.95), quantile(&errors, 1.0));
        eprintln!(
            "beacons seed {seed}: error p95 {p95:.3} max {max:.3} m, mode {:?}",
            loc.mode()
        );
        assert!(max < 0.3, "seed {seed}: max {max}");
        assert_eq!(loc.mode(), Mode::Tracking);
    }
}

fn short_run(seed: u64) -> Vec<Pose> {
    let world = World::hall();
    let start = Pose::new(1.2, 1.2, 0.0);
    let mut sim = Sim::new(
        world.clone(),
        start,
        World::hall_loop(),
        Realism::default(),
        9,
    );
    let mut loc = Localizer::new(&world.map, Params::default(), seed).unwrap();
    loc.predict(sim.odom);
    loc.init_pose(start, 0.05, 0.05);
    let mut out = Vec::new();
    for _ in 0..100 {
        sim.step(0.1, true);
        let beams = sim.scan();
        loc.update_ranges(sim.odom, &beams, sim.t_s);
        out.push(loc.estimate().pose);
    }
    out
}

#[test]
fn deterministic_for_a_seed() {
    assert_eq!(short_run(5), short_run(5));
    assert_ne!(short_run(5), short_run(6));
}

#[test]
fn estimate_and_map_from_odom_agree() {
    let world = World::hall();
    let mut loc = Localizer::new(&world.map, Params::default(), 1).unwrap();
    let odom = Pose::new(3.0, -1.0, 0.4);
    loc.predict(odom);
    loc.init_pose(Pose::new(2.0, 2.0, 1.0), 0.0, 0.0);
    let est = loc.estimate().pose;
    assert!(est.distance(&Pose::new(2.0, 2.0, 1.0)) < 1e-9);
    let back = loc.map_from_odom().compose(&odom);
    assert!(back.distance(&est) < 1e-9 && (back.yaw - est.yaw).abs() < 1e-9);
    // Odometry below the update threshold: the estimate follows it.
    let odom2 = odom.compose(&Pose::new(0.03, 0.0, 0.0));
    loc.predict(odom2);
    let want = Pose::new(2.0, 2.0, 1.0).compose(&Pose::new(0.03, 0.0, 0.0));
    assert!(loc.estimate().pose.distance(&want) < 1e-9);
}

#[test]
fn bad_maps_and_params_are_errors() {
    let good = World::hall().map;
    let zero = MapGeometry {
        width_m: 0.0,
        ..good.clone()
    };
    assert!(matches!(
        Localizer::new(&zero, Params::default(), 1),
        Err(LocalizerError::BadMap(_))
    ));
    let nan = MapGeometry {
        height_m: f64::NAN,
        ..good.clone()
    };
    assert!(Localizer::new(&nan, Params::default(), 1).is_err());
    let bad_poly = MapGeometry {
        polygons: vec![vec![[1.0, f64::INFINITY]]],
        ..good.clone()
    };
    assert!(Localizer::new(&bad_poly, Params::default(), 1).is_err());
    // An empty polygon is nothing to draw.
    let empty_poly = MapGeometry {
        polygons: vec![vec![]],
        ..good.clone()
    };
    assert!(Localizer::new(&empty_poly, Params::default(), 1).is_ok());
    // A map with no room for the robot.
    let full = MapGeometry {
        width_m: 2.0,
        height_m: 2.0,
        wall_m: 0.1,
        polygons: vec![vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]],
    };
    assert!(matches!(
        Localizer::new(&full, Params::default(), 1),
        Err(LocalizerError::NoFreeSpace { .. })
    ));
    for p in [
        Params {
            sigma_hit_m: -0.1,
            ..Params::default()
        },
        Params {
            alpha1: -1.0,
            ..Params::default()
        },
        Params {
            min_particles: 0,
            ..Params::default()
        },
        Params {
            max_particles: 10,
            ..Params::default()
        },
        Params {
            cell_m: f64::NAN,
            ..Params::default()
        },
        Params {
            kld_err: 0.0,
            ..Params::default()
        },
        Params {
            z_rand: 0.0,
            z_short: 0.0,
            ..Params::default()
        },
        Params {
            max_skip_fraction: 1.5,
            ..Params::default()
        },
    ] {
        let e = Localizer::new(&good, p, 1).unwrap_err();
        assert!(matches!(e, LocalizerError::BadParam(_)), "{e}");
    }
    // set_map refuses a bad map and keeps the old one.
    let mut loc = Localizer::new(&good, Params::default(), 1).unwrap();
    loc.init_pose(Pose::new(1.2, 1.2, 0.0), 0.02, 0.02);
    let n = loc.particles().len();
    assert!(loc.set_map(&zero).is_err());
    assert!(loc.set_map(&empty_poly).is_ok());
    assert_eq!(loc.particles().len(), n, "set_map keeps the particles");
}

#[test]
fn bad_readings_are_ignored_never_panic() {
    let world = World::hall();
    let mut loc = Localizer::new(&world.map, Params::default(), 1).unwrap();
    let start = Pose::new(1.2, 1.2, 0.0);
    loc.predict(Pose::default());
    loc.init_pose(start, 0.02, 0.02);
    let bad = [
        Beam {
            bearing_rad: 0.0,
            mount_m: 0.2,
            range_m: f64::NAN,
            max_range_m: 2.0,
            hit: true,
        },
        Beam {
            bearing_rad: f64::NAN,
            mount_m: 0.2,
            range_m: 1.0,
            max_range_m: 2.0,
            hit: true,
        },
        Beam {
            bearing_rad: 0.0,
            mount_m: 0.2,
            range_m: -1.0,
            max_range_m: 2.0,
            hit: true,
        },
        Beam {
            bearing_rad: 0.0,
            mount_m: 0.2,
            range_m: 1.0,
            max_range_m: -2.0,
            hit: true,
        },
        Beam {
            bearing_rad: 0.0,
            mount_m: f64::INFINITY,
            range_m: 1.0,
            max_range_m: 2.0,
            hit: true,
        },
    ];
    let rep = loc.update_ranges(Pose::default(), &bad, 0.1);
    assert_eq!((rep.used_beams, rep.skipped_beams), (0, 0));
    let rep = loc.update_ranges(Pose::default(), &[], 0.2);
    assert_eq!(rep.used_beams, 0);
    // Non-finite odometry and clock are ignored.
    loc.predict(Pose::new(f64::NAN, 0.0, 0.0));
    let ok = Beam {
        bearing_rad: 0.0,
        mount_m: 0.2,
        range_m: 1.0,
        max_range_m: 2.0,
        hit: true,
    };
    loc.update_ranges(Pose::new(0.0, f64::INFINITY, 0.0), &[ok], f64::NAN);
    let b = [
        BeaconReading {
            position: [f64::NAN, 0.0],
            range_m: 1.0,
        },
        BeaconReading {
            position: [1.0, 1.0],
            range_m: -3.0,
        },
    ];
    assert_eq!(loc.update_beacons(Pose::default(), &b, 0.3).used_beams, 0);
    loc.init_pose(Pose::new(f64::NAN, 0.0, 0.0), 0.1, 0.1);
    loc.init_pose(start, f64::NAN, -1.0);
    let est = loc.estimate();
    assert!(
        est.pose.is_finite() && est.pose.distance(&start) < 0.1,
        "{est:?}"
    );
    assert!(est.covariance.iter().all(|c| c.is_finite()));
    // A robot standing in a wall still gives numbers.
    loc.init_pose(Pose::new(0.05, 0.05, 0.0), 0.0, 0.0);
    let rep = loc.update_ranges(Pose::default(), &[ok], 0.4);
    assert!(rep.match_score.is_finite());
    assert!(loc.estimate().pose.is_finite());
}

#[test]
fn init_calls_are_reported_once() {
    let world = World::hall();
    let mut sim = Sim::new(
        world.clone(),
        Pose::new(1.2, 1.2, 0.0),
        vec![],
        Realism::default(),
        1,
    );
    let mut loc = Localizer::new(&world.map, Params::default(), 1).unwrap();
    loc.predict(sim.odom);
    loc.init_pose(Pose::new(1.2, 1.2, 0.0), 0.02, 0.02);
    let beams = sim.scan();
    let rep = loc.update_ranges(sim.odom, &beams, 0.1);
    assert_eq!(rep.mode_changed.map(|c| c.0), Some(Mode::Tracking));
    assert_eq!(loc.update_ranges(sim.odom, &beams, 0.2).mode_changed, None);
    loc.init_global("operator asked");
    let rep = loc.update_ranges(sim.odom, &beams, 0.3);
    let (mode, why) = rep.mode_changed.unwrap();
    assert_eq!(mode, Mode::Relocalizing);
    assert!(why.contains("operator asked"), "{why}");
}
