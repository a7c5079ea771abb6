//! Odometry self-calibration on a long drive through a museum: the estimate
//! converges toward the simulated robot's systematic errors, and the
//! tracking error is no worse (mostly lower) than the same drive's without
//! calibration.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use guia_localizer::{Localizer, OdomCalibration, Params, Pose};
use support::sim::{quantile, random_route, Realism, Sim, World};

const DT_S: f64 = 0.05;

/// Drives `distance_m` of a random route through a museum of 18 cases;
/// returns the pose errors and the final calibration.
fn drive(
    seed: u64,
    params: Params,
    realism: Realism,
    distance_m: f64,
) -> (Vec<f64>, OdomCalibration) {
    let world = World::museum(18, seed);
    let route = random_route(&world, 40, 0.5, seed);
    let start = Pose::new(route[0][0], route[0][1], 0.0);
    let mut sim = Sim::new(world.clone(), start, route, realism, seed);
    let mut loc = Localizer::new(&world.map, params, seed).unwrap();
    loc.predict(sim.odom);
    loc.init_pose(sim.truth, 0.02, 0.02);
    let mut errors = Vec::new();
    let mut k = 0u64;
    while sim.travelled_m < distance_m {
        sim.step(DT_S, true);
        k += 1;
        if k % 2 == 0 {
            let beams = sim.scan();
            let rep = loc.update_ranges(sim.odom, &beams, sim.t_s);
            if let Some((m, why)) = rep.mode_changed {
                if std::env::var("LOC_DEBUG").is_ok() {
                    let e = loc.estimate().pose.distance(&sim.truth);
                    eprintln!("  t {:.1} {m:?} {why} (error {e:.2} m)", sim.t_s);
                }
            }
            errors.push(loc.estimate().pose.distance(&sim.truth));
        } else {
            loc.predict(sim.odom);
        }
    }
    (errors, loc.odom_calibration().0)
}

#[test]
fn calibration_converges_and_the_worst_error_falls() {
    // The simulated odometry: the left wheel measures 0.8 % long (the true
    // heading change per metre is 0.008 / b more than the odometry's, d =
    // +0.008), and it integrates with a wheelbase 2 % long (e = -0.02).
    let realism = Realism {
        wheel_error: 0.008,
        wheelbase_error: 0.02,
        slip_m_per_sqrt_m: 0.01,
        ..Realism::default()
    };
    let (want_d, want_e) = (0.008, -0.02);
    let (mut p95s, mut maxes) = ([0.0; 2], [0.0; 2]);
    for seed in [1, 2, 3] {
        let on = Params {
            odom_cal_gain: 1.0,
            ..Params::default()
        };
        let (err_cal, cal) = drive(seed, on, realism, 120.0);
        let off = Params {
            odom_cal_gain: 0.0,
            ..Params::default()
        };
        let (err_off, _) = drive(seed, off, realism, 120.0);
        let (p95_cal, p95_off) = (quantile(&err_cal, 0.95), quantile(&err_off, 0.95));
        eprintln!(
            "seed {seed}: calibration d {:+.4} (want {want_d:+.3}) e {:+.4} (want {want_e:+.3}); p95 {p95_cal:.3} m with, {p95_off:.3} m without; max {:.3} / {:.3}",
            cal.wheel_ratio,
            cal.wheelbase,
            quantile(&err_cal, 1.0),
            quantile(&err_off, 1.0),
        );
        assert!(
            (cal.wheel_ratio - want_d).abs() < 0.004,
            "seed {seed}: {cal:?}"
        );
        assert!(
            (cal.wheelbase - want_e).abs() < 0.01,
            "seed {seed}: {cal:?}"
        );
        assert!(p95_cal < 0.06, "seed {seed}: p95 {p95_cal}");
        p95s[0] += p95_cal;
        p95s[1] += p95_off;
        maxes[0] += quantile(&err_cal, 1.0);
        maxes[1] += quantile(&err_off, 1.0);
    }
    // The slip, not the systematic error, dominates the typical error on a
    // map this rich (p95 about the same); the worst, after the longest
    // stretches between cases, falls.
    assert!(p95s[0] < 1.1 * p95s[1], "p95 with {p95s:?}");
    assert!(maxes[0] < maxes[1], "max with {maxes:?}");
}
