//! The estimate never rests where the robot cannot stand, and the filter
//! holds over a range of beam-model sharpness.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use guia_localizer::{Localizer, Mode, Params, Pose};
use support::sim::{quantile, Realism, Sim, World};

const DT_S: f64 = 0.05;

#[test]
fn particles_inside_a_case_die_and_an_estimate_there_is_lost() {
    let world = World::hall();
    // The robot stands by the case at (6.0, 4.0) (0.9 m square); the filter
    // is told it is in the case's middle.
    let truth = Pose::new(6.0, 3.0, 1.57);
    let mut sim = Sim::new(
        world.clone(),
        truth,
        vec![[6.0, 3.0]],
        Realism::default(),
        5,
    );
    let mut loc = Localizer::new(&world.map, Params::default(), 5).unwrap();
    loc.predict(sim.odom);
    loc.init_pose(Pose::new(6.0, 4.0, 1.57), 0.3, 0.05);
    let inside = |loc: &Localizer| {
        loc.particles()
            .iter()
            .filter(|p| loc.field().distance(p.pose.x, p.pose.y) < 0.1)
            .map(|p| p.weight)
            .sum::<f64>()
    };
    let before = inside(&loc);
    let mut lost = false;
    for k in 0..100 {
        sim.step(DT_S, false);
        let beams = sim.scan();
        let rep = loc.update_ranges(sim.odom, &beams, sim.t_s);
        if k == 0 {
            let after = inside(&loc);
            eprintln!("weight inside the case: {before:.2} before, {after:.3} after one scan");
            assert!(after < 0.01 * before.max(1e-9) + 1e-3, "{after}");
        }
        if let Some((m, why)) = rep.mode_changed {
            eprintln!("t {:.1}: {m:?} {why}", sim.t_s);
            lost |= m == Mode::Relocalizing;
        }
        let est = loc.estimate().pose;
        if loc.mode() == Mode::Tracking && k > 30 {
            assert!(
                loc.field().distance(est.x, est.y) > 0.1,
                "tracking inside the case at {est:?}"
            );
        }
    }
    assert!(lost, "a filter told it is inside a case must find out");
    let err = loc.estimate().pose.distance(&sim.truth);
    assert!(
        loc.mode() != Mode::Tracking || err < 0.2,
        "tracking {err:.2} m off"
    );
}

/// A drive round the hall with visitors at a given `sigma_hit_m`.
fn tour(seed: u64, sigma_hit_m: f64) -> (f64, f64, usize) {
    let world = World::hall();
    let start = Pose::new(1.2, 1.2, 0.0);
    let realism = Realism {
        visitors: 3,
        ..Realism::default()
    };
    let mut sim = Sim::new(world.clone(), start, World::hall_loop(), realism, seed);
    let params = Params {
        sigma_hit_m,
        ..Params::default()
    };
    let mut loc = Localizer::new(&world.map, params, seed).unwrap();
    loc.predict(sim.odom);
    loc.init_pose(start, 0.05, 0.05);
    let (mut errors, mut not_tracking) = (Vec::new(), 0);
    let mut k = 0u64;
    while sim.travelled_m < 60.0 {
        sim.step(DT_S, true);
        k += 1;
        if k % 2 == 0 {
            let beams = sim.scan();
            loc.update_ranges(sim.odom, &beams, sim.t_s);
            errors.push(loc.estimate().pose.distance(&sim.truth));
            not_tracking += usize::from(loc.mode() != Mode::Tracking);
        } else {
            loc.predict(sim.odom);
        }
    }
    (
        quantile(&errors, 0.95),
        quantile(&errors, 1.0),
        not_tracking,
    )
}

#[test]
fn the_beam_sharpness_is_not_critical() {
    for sigma in [0.02, 0.04, 0.06] {
        for seed in [1, 2] {
            let (p95, max, nt) = tour(seed, sigma);
            eprintln!(
                "sigma_hit_m {sigma}: seed {seed}: p95 {p95:.3} max {max:.3} not tracking {nt}"
            );
            assert!(
                p95 < 0.08 && max < 0.3 && nt == 0,
                "sigma {sigma} seed {seed}"
            );
        }
    }
}
