//! The distance field and its ray casts against exact segment intersection
//! (the simulator's, which shares no code with the field).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use guia_localizer::DistanceField;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use support::sim::{quantile, World};

fn compare(world: &World, cell_m: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let field = DistanceField::build(&world.map, cell_m).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut trace_err, mut march_err) = (Vec::new(), Vec::new());
    let (w, h) = (world.map.width_m, world.map.height_m);
    while trace_err.len() < 3000 {
        let p = [rng.gen_range(0.0..w), rng.gen_range(0.0..h)];
        if world.clearance(p) < 0.05 {
            continue;
        }
        let a: f64 = rng.gen_range(-3.2..3.2);
        let (dx, dy) = (a.cos(), a.sin());
        let exact = world.cast(p[0], p[1], dx, dy, 2.0, &[]);
        trace_err.push((field.sphere_trace(p[0], p[1], dx, dy, 2.0) - exact).abs());
        march_err.push((field.march(p[0], p[1], dx, dy, 2.0) - exact).abs());
    }
    (trace_err, march_err)
}

#[test]
fn sphere_trace_matches_exact_intersection() {
    for (name, world) in [("hall", World::hall()), ("museum", World::museum(30, 7))] {
        let (trace, march) = compare(&world, 0.02, 11);
        let (p50, p90, p99) = (
            quantile(&trace, 0.5),
            quantile(&trace, 0.9),
            quantile(&trace, 0.99),
        );
        let far = trace.iter().filter(|&&e| e > 0.1).count() as f64 / trace.len() as f64;
        eprintln!(
            "{name}: sphere trace error p50 {p50:.4} p90 {p90:.4} p99 {p99:.4} m, {:.1} % over 0.1 m \
             (rays grazing an edge within a cell); march p90 {:.4} p99 {:.4}",
            100.0 * far,
            quantile(&march, 0.9),
            quantile(&march, 0.99)
        );
        assert!(p50 < 0.01, "{name}: p50 {p50}");
        assert!(p90 < 0.025, "{name}: p90 {p90}");
        assert!(p99 < 0.1, "{name}: p99 {p99}");
        assert!(far < 0.02, "{name}: {far}");
        assert!(quantile(&march, 0.9) < 0.025);
    }
}

#[test]
fn distance_matches_exact_clearance() {
    let world = World::hall();
    let field = DistanceField::build(&world.map, 0.02).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut errors = Vec::new();
    while errors.len() < 3000 {
        let p = [rng.gen_range(0.0..12.0), rng.gen_range(0.0..8.0)];
        let exact = world.clearance(p);
        if exact <= 0.0 {
            assert!(
                field.distance(p[0], p[1]) < 0.03,
                "{p:?} inside an obstacle"
            );
            continue;
        }
        errors.push((field.distance(p[0], p[1]) - exact).abs());
    }
    let max = quantile(&errors, 1.0);
    eprintln!(
        "distance error p50 {:.4} max {max:.4} m",
        quantile(&errors, 0.5)
    );
    // Cell-centre distances, edges rasterized: within two cells.
    assert!(max < 0.04, "max {max}");
}
