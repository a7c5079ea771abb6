//! Properties over random maps (seeded): every path keeps its clearance
//! (checked with parry2d's distances to the raw obstacles, independent of
//! the inflation), and its length is within 1 % of an independent
//! shortest-path reference on the same inflated polygons (all-pairs
//! visibility with a separating-axis test, Dijkstra). A start inside the
//! inflation, no deeper than the safety distance, first leaves it by a step
//! that keeps the body clear, then the same holds from there.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use guia_global_planner::coastal::{Coastal, Landmarks};
use guia_global_planner::planner::{self, PlanParams, Status};
use guia_map::geom::{self, Point};
use guia_map::{inflate, Map, Obstacle, ObstacleKind};
use parry2d::na::{Isometry2, Point2};
use parry2d::shape::{Polyline, Segment};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const WALL: f64 = 0.1;

fn random_polygon(rng: &mut ChaCha8Rng, (w, h): (f64, f64)) -> Vec<Point> {
    let c = Point::new(rng.gen_range(0.8..w - 0.8), rng.gen_range(0.8..h - 0.8));
    let n = rng.gen_range(3..8);
    // Star-shaped around c with sorted angles: simple, often non-convex.
    let mut angles: Vec<f64> = (0..n)
        .map(|_| rng.gen_range(0.0..std::f64::consts::TAU))
        .collect();
    angles.sort_by(f64::total_cmp);
    angles.dedup_by(|a, b| (*a - *b).abs() < 0.2);
    if angles.len() < 3 {
        angles = vec![0.0, 2.1, 4.2];
    }
    angles
        .iter()
        .map(|a| {
            let r = rng.gen_range(0.15..0.7);
            Point::new(
                (c.x + r * a.cos()).clamp(0.0, w),
                (c.y + r * a.sin()).clamp(0.0, h),
            )
        })
        .collect()
}

fn random_map(rng: &mut ChaCha8Rng, size: (f64, f64), counts: std::ops::Range<usize>) -> Map {
    let count = rng.gen_range(counts);
    let mut obstacles = Vec::new();
    while obstacles.len() < count {
        let points = random_polygon(rng, size);
        if geom::first_self_intersection(&points).is_some()
            || geom::signed_area(&points).abs() < 1e-3
        {
            continue;
        }
        obstacles.push(Obstacle {
            points: geom::to_ccw(&points),
            kind: ObstacleKind::Static,
            id: String::new(),
            line: 0,
        });
    }
    Map {
        id: "random".into(),
        width_m: size.0,
        height_m: size.1,
        wall_m: WALL,
        units_per_m: 100.0,
        source_path: String::new(),
        obstacles,
    }
}

fn f32p(p: &Point) -> Point2<f32> {
    Point2::new(p.x as f32, p.y as f32)
}

/// Clearance of a path from the raw obstacles and the wall band (parry2d, f32).
fn clearance(map: &Map, path: &[Point]) -> f64 {
    let id = Isometry2::identity();
    let mut best = f64::INFINITY;
    for o in &map.obstacles {
        let n = o.points.len() as u32;
        let line = Polyline::new(
            o.points.iter().map(f32p).collect(),
            Some((0..n).map(|i| [i, (i + 1) % n]).collect()),
        );
        for pair in path.windows(2) {
            for p in pair {
                assert!(
                    !geom::point_in_polygon(p, &o.points),
                    "waypoint {p:?} inside an obstacle"
                );
            }
            let seg = Segment::new(f32p(&pair[0]), f32p(&pair[1]));
            let d =
                parry2d::query::distance(&id, &seg, &id, &line).expect("segment-polyline distance");
            best = best.min(f64::from(d));
        }
    }
    for p in path {
        let (w, width, height) = (map.wall_m, map.width_m, map.height_m);
        best = best.min(
            (p.x - w)
                .min(p.y - w)
                .min(width - w - p.x)
                .min(height - w - p.y),
        );
    }
    best
}

/// Separating-axis test: does segment ab overlap the open interior of convex `poly` by more than `tol`?
fn sat_blocks(a: &Point, b: &Point, poly: &[Point], tol: f64) -> bool {
    let mut axes: Vec<(f64, f64)> = Vec::new();
    let n = poly.len();
    for i in 0..n {
        let e = poly[(i + 1) % n] - poly[i];
        axes.push((-e.y, e.x));
    }
    let d = b - a;
    axes.push((-d.y, d.x));
    for (x, y) in axes {
        let len = (x * x + y * y).sqrt();
        if len < 1e-15 {
            continue;
        }
        let proj = |p: &Point| (p.x * x + p.y * y) / len;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in poly {
            lo = lo.min(proj(p));
            hi = hi.max(proj(p));
        }
        let (s0, s1) = (proj(a).min(proj(b)), proj(a).max(proj(b)));
        if s1 <= lo + tol || s0 >= hi - tol {
            return false;
        }
    }
    true
}

/// All-pairs visibility + Dijkstra on the inflated polygons: the reference length.
fn reference(inf: &guia_map::Inflation, s: Point, g: Point) -> Option<f64> {
    let polys: Vec<&Vec<Point>> = inf.polygons.iter().map(|p| &p.points).collect();
    let boxes: Vec<(Point, Point)> = polys.iter().map(|q| geom::bounds(q)).collect();
    let blocked = |a: &Point, b: &Point| {
        polys.iter().zip(&boxes).any(|(q, (lo, hi))| {
            a.x.max(b.x) > lo.x
                && a.x.min(b.x) < hi.x
                && a.y.max(b.y) > lo.y
                && a.y.min(b.y) < hi.y
                && sat_blocks(a, b, q, 1e-7)
        })
    };
    let free = |p: &Point| {
        inf.in_bounds(p)
            && !polys
                .iter()
                .any(|q| geom::strictly_inside_convex(p, q, 1e-7))
    };
    if !free(&s) || !free(&g) {
        return None;
    }
    let mut nodes = vec![s, g];
    nodes.extend(
        polys
            .iter()
            .flat_map(|q| q.iter().copied())
            .filter(|p| free(p)),
    );
    let n = nodes.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    dist[0] = 0.0;
    for _ in 0..n {
        let u = (0..n)
            .filter(|&i| !done[i])
            .min_by(|&i, &j| dist[i].total_cmp(&dist[j]))?;
        if dist[u].is_infinite() {
            return None;
        }
        if u == 1 {
            return Some(dist[1]);
        }
        done[u] = true;
        for v in 0..n {
            if done[v] {
                continue;
            }
            let len = (nodes[v] - nodes[u]).norm();
            if dist[u] + len < dist[v] && !blocked(&nodes[u], &nodes[v]) {
                dist[v] = dist[u] + len;
            }
        }
    }
    None
}

/// One attempt at the given radius and safety (no replans).
fn no_replan(radius: f64, safety: f64) -> PlanParams {
    PlanParams {
        radius_m: radius,
        safety_m: safety,
        min_safety_m: 0.0,
        reduce_percent: 20.0,
        max_replan: 0,
    }
}

fn check_random_maps(
    seed: u64,
    cases: usize,
    queries: usize,
    size: (f64, f64),
    counts: std::ops::Range<usize>,
) -> (usize, usize, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut ok, mut none, mut escaped) = (0, 0, 0);
    for case in 0..cases {
        let map = random_map(&mut rng, size, counts.clone());
        let radius = 0.2;
        let safety = rng.gen_range(0.0..0.35);
        let inf = inflate(&map, &[], radius, safety);
        let graph = Arc::new(planner::graph_of(&inf));
        let params = no_replan(radius, safety);
        for _ in 0..queries {
            let s = Point::new(rng.gen_range(0.0..size.0), rng.gen_range(0.0..size.1));
            let g = Point::new(rng.gen_range(0.0..size.0), rng.gen_range(0.0..size.1));
            let out = planner::plan(s, g, &params, |_| Ok(graph.clone()));
            let mut want = reference(&inf, s, g);
            let mut path = out.path.as_slice();
            if out.status == Status::Ok && out.reason.contains("leaves it first") {
                // A start inside the inflation, no deeper than the safety
                // distance: the first step leaves it (keeping the body clear),
                // the rest is a path from there like any other.
                escaped += 1;
                let step = (path[1] - path[0]).norm();
                assert!(
                    want.is_none() && step <= safety + 2e-3,
                    "case {case}: {step}"
                );
                assert!(clearance(&map, &path[..2]) >= radius - 1e-4, "case {case}");
                want = reference(&inf, path[1], g).map(|best| best + step);
                path = &path[1..];
            }
            match (out.status, want) {
                (Status::Ok, Some(best)) => {
                    ok += 1;
                    let c = clearance(&map, path);
                    assert!(
                        c >= radius + safety - 1e-4,
                        "case {case}: clearance {c} < {}",
                        radius + safety
                    );
                    let len: f64 = out.path.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
                    assert!((len - out.cost_m).abs() < 1e-9);
                    assert!(
                        len <= best * 1.01 + 1e-9 && len >= best * 0.99 - 1e-9,
                        "case {case}: {len} vs reference {best}"
                    );
                }
                (Status::Ok, None) => panic!(
                    "case {case}: a path where the reference finds none: {:?}",
                    out.path
                ),
                (_, Some(best)) => panic!(
                    "case {case}: {:?} ({}) but the reference finds {best}",
                    out.status, out.reason
                ),
                (_, None) => none += 1,
            }
        }
    }
    (ok, none, escaped)
}

#[test]
fn paths_keep_clearance_and_are_optimal_on_random_maps() {
    let (ok, none, escaped) = check_random_maps(20061, 120, 6, (12.0, 8.0), 4..14);
    assert!(
        ok > 200 && none > 20 && escaped > 5,
        "a useful mix: {ok} paths ({escaped} leaving the inflation first), {none} without"
    );
}

#[test]
fn optimal_on_dense_maps_where_searches_stop_early() {
    // Many small obstacles on a large floor: each vertex's search ends long
    // before it has seen the whole map, so the early stop is what is tested.
    let (ok, _, _) = check_random_maps(7, 6, 5, (30.0, 20.0), 40..50);
    assert!(ok >= 10, "{ok} paths");
}

#[test]
fn museum_tour_plans_at_the_seed_defaults() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let map = guia_map::load_map(&root.join("maps/museo/map.xml"))
        .expect("museo map")
        .value;
    let tour = guia_map::load_tour(&root.join("maps/museo/tour.xml"), &map)
        .expect("museo tour")
        .value;
    assert!(tour.goals.len() >= 6);
    let graph = Arc::new(planner::graph_of(&inflate(&map, &[], 0.2, 0.6)));
    let params = PlanParams {
        radius_m: 0.2,
        safety_m: 0.6,
        min_safety_m: 0.04,
        reduce_percent: 20.0,
        max_replan: 0,
    };
    for leg in tour.goals.windows(2) {
        let out = planner::plan(leg[0].position, leg[1].position, &params, |_| {
            Ok(graph.clone())
        });
        assert_eq!(
            out.status,
            Status::Ok,
            "{} -> {}: {}",
            leg[0].id,
            leg[1].id,
            out.reason
        );
        assert!(clearance(&map, &out.path) >= 0.8 - 1e-4);
    }
    // The charging station of maps/museo/README.md is free and reachable.
    let charger = Point::new(1.5, 12.0);
    let out = planner::plan(charger, tour.goals[0].position, &params, |_| {
        Ok(graph.clone())
    });
    assert_eq!(out.status, Status::Ok, "{}", out.reason);
}

#[test]
fn coastal_paths_keep_clearance_and_never_cost_more_than_the_shortest() {
    // Random floors, every obstacle seen (some glass: not seen): the coastal
    // plan reaches what the shortest plan reaches, keeps the same clearance
    // from the raw obstacles, and costs no more by the coastal cost.
    let mut rng = ChaCha8Rng::seed_from_u64(1999);
    let size = (16.0, 10.0);
    let (mut detours, mut plans) = (0, 0);
    for case in 0..40 {
        let map = random_map(&mut rng, size, 2..8);
        let seen: Vec<Vec<Point>> = map
            .obstacles
            .iter()
            .filter(|_| rng.gen_bool(0.7))
            .map(|o| o.points.clone())
            .collect();
        let (lo, hi) = (Point::new(0.0, 0.0), Point::new(size.0, size.1));
        let walls = Some((
            Point::new(WALL, WALL),
            Point::new(size.0 - WALL, size.1 - WALL),
        ));
        let coastal = Coastal {
            landmarks: Landmarks::new(&seen, walls, lo, hi, 0.1).unwrap(),
            reach_m: 1.4,
            weight: 3.0,
            grid_m: 0.2,
        };
        let (radius, safety) = (0.2, rng.gen_range(0.0..0.35));
        let inf = inflate(&map, &[], radius, safety);
        let graph = Arc::new(planner::graph_of(&inf));
        let params = no_replan(radius, safety);
        for _ in 0..5 {
            let s = Point::new(rng.gen_range(0.0..size.0), rng.gen_range(0.0..size.1));
            let g = Point::new(rng.gen_range(0.0..size.0), rng.gen_range(0.0..size.1));
            let shortest = planner::plan(s, g, &params, |_| Ok(graph.clone()));
            let out = planner::plan_with(s, g, &params, Some(&coastal), |_| Ok(graph.clone()));
            assert_eq!(out.status, shortest.status, "case {case}: {}", out.reason);
            if out.status != Status::Ok || out.reason.contains("leaves it first") {
                continue;
            }
            plans += 1;
            assert_eq!((out.path[0], out.path[out.path.len() - 1]), (s, g));
            let c = clearance(&map, &out.path);
            assert!(c >= radius + safety - 1e-4, "case {case}: clearance {c}");
            let len: f64 = out.path.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            assert!((len - out.cost_m).abs() < 1e-9);
            assert!(len >= shortest.cost_m - 1e-9);
            assert!(
                coastal.cost(&out.path) <= coastal.cost(&shortest.path) + 1e-9,
                "case {case}"
            );
            if coastal.path_blind_m(&out.path) < coastal.path_blind_m(&shortest.path) - 0.5 {
                detours += 1;
            }
        }
    }
    assert!(
        plans > 60 && detours > 10,
        "{plans} plans, {detours} less blind"
    );
}
