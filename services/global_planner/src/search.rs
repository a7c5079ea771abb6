//! One query on a built graph: connect start and goal, then A* with the
//! Euclidean heuristic (admissible and consistent, so the path is the
//! shortest on the graph).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use guia_map::geom::Point;

use crate::visgraph::VisGraph;

/// The answer of one query.
#[derive(Debug, Clone, PartialEq)]
pub enum Query {
    /// Waypoints from start to goal and their length (metres).
    Path(Vec<Point>, f64),
    StartBlocked(String),
    GoalBlocked(String),
    NoPath,
}

#[derive(PartialEq)]
struct Open {
    f: f64,
    g: f64,
    node: u32,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on f, ties to the larger g (deeper first).
        other
            .f
            .total_cmp(&self.f)
            .then_with(|| self.g.total_cmp(&other.g))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

fn blocked_reason(graph: &VisGraph, p: &Point) -> Option<String> {
    let s = &graph.space;
    if !s.in_bounds(p) {
        return Some(format!(
            "({:.3}, {:.3}) is outside the free area [{:.3}, {:.3}] x [{:.3}, {:.3}] (map border + wall + radius + safety)",
            p.x, p.y, s.lo.x, s.hi.x, s.lo.y, s.hi.y
        ));
    }
    s.containing(p, None).map(|k| {
        format!(
            "({:.3}, {:.3}) is inside inflated obstacle #{k} (closer than radius + safety)",
            p.x, p.y
        )
    })
}

/// How deep inside the inflation a start may be and still be planned from:
/// the robot stops a few cm from where it was sent, so a leg may begin just
/// inside a band its planner kept it out of (a table corner's, squeezing
/// through a door at a reduced safety distance). Deeper, it is blocked: the
/// seed's trapped robot needs a reduced safety distance, not an escape.
pub const START_ESCAPE_M: f64 = 0.05;

/// The free point nearest `p` (in bounds and outside every inflated
/// obstacle) within `max_m`, to 2.5 mm and 32 directions, 1 mm clear of the edge.
pub fn nearest_free(graph: &VisGraph, p: &Point, max_m: f64) -> Option<Point> {
    const STEP_M: f64 = 0.0025;
    const DIRECTIONS: usize = 32;
    let s = &graph.space;
    let free = |q: &Point| s.in_bounds(q) && s.containing(q, None).is_none();
    let rings = (max_m / STEP_M).ceil() as usize;
    (1..=rings).find_map(|k| {
        let r = (k as f64 * STEP_M).min(max_m);
        (0..DIRECTIONS)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / DIRECTIONS as f64;
                Point::new(p.x + r * a.cos(), p.y + r * a.sin())
            })
            .filter(|q| free(q))
            .map(|q| {
                // 1 mm farther out along the same way, off the edge itself.
                let out = q + (q - p) * (0.001 / r);
                if free(&out) {
                    out
                } else {
                    q
                }
            })
            .next()
    })
}

/// Shortest path from `start` to `goal` on the graph. A start up to
/// [`START_ESCAPE_M`] inside the inflation leaves it by the shortest way
/// first (the path's first leg).
pub fn query(graph: &VisGraph, start: &Point, goal: &Point) -> Query {
    if let Some(why) = blocked_reason(graph, start) {
        return match nearest_free(graph, start, START_ESCAPE_M) {
            Some(exit) => match query(graph, &exit, goal) {
                Query::Path(mut path, cost) => {
                    path.insert(0, *start);
                    Query::Path(path, cost + (exit - start).norm())
                }
                other => other,
            },
            None => Query::StartBlocked(format!("start {why}")),
        };
    }
    if let Some(why) = blocked_reason(graph, goal) {
        return Query::GoalBlocked(format!("goal {why}"));
    }
    if graph.space.segment_clear(start, goal) {
        return Query::Path(vec![*start, *goal], (goal - start).norm());
    }
    let n = graph.node_count();
    let (s_id, g_id) = (n as u32, n as u32 + 1);
    let from_start = graph.visible_from_point(start);
    let to_goal = graph.visible_from_point(goal);
    if from_start.is_empty() || to_goal.is_empty() {
        return Query::NoPath;
    }
    let mut goal_edge = vec![f64::NAN; n];
    for &w in &to_goal {
        goal_edge[w as usize] = (graph.node(w as usize) - goal).norm();
    }
    let pos = |i: u32| -> Point {
        if i == s_id {
            *start
        } else if i == g_id {
            *goal
        } else {
            graph.node(i as usize)
        }
    };
    let mut best = vec![f64::INFINITY; n + 2];
    let mut parent = vec![u32::MAX; n + 2];
    let mut heap = BinaryHeap::new();
    best[s_id as usize] = 0.0;
    heap.push(Open {
        f: (goal - start).norm(),
        g: 0.0,
        node: s_id,
    });
    while let Some(Open { g, node, .. }) = heap.pop() {
        if g > best[node as usize] {
            continue;
        }
        if node == g_id {
            let mut path = vec![*goal];
            let mut at = node;
            while parent[at as usize] != u32::MAX {
                at = parent[at as usize];
                path.push(pos(at));
            }
            path.reverse();
            return Query::Path(path, g);
        }
        let mut relax = |next: u32, len: f64, heap: &mut BinaryHeap<Open>| {
            let cand = g + len;
            if cand < best[next as usize] {
                best[next as usize] = cand;
                parent[next as usize] = node;
                heap.push(Open {
                    f: cand + (pos(next) - goal).norm(),
                    g: cand,
                    node: next,
                });
            }
        };
        if node == s_id {
            for &w in &from_start {
                relax(w, (graph.node(w as usize) - start).norm(), &mut heap);
            }
            continue;
        }
        let goal_len = goal_edge[node as usize];
        if !goal_len.is_nan() {
            relax(g_id, goal_len, &mut heap);
        }
        for &(w, len) in graph.neighbours(node as usize) {
            relax(w, len, &mut heap);
        }
    }
    Query::NoPath
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::visgraph::Space;

    /// A 10 m x 4 m floor with one inflated case, [4, 6] x [1, 3].
    fn floor() -> VisGraph {
        let case = vec![
            Point::new(4.0, 1.0),
            Point::new(6.0, 1.0),
            Point::new(6.0, 3.0),
            Point::new(4.0, 3.0),
        ];
        VisGraph::build(Space::new(
            &[case],
            Point::new(0.0, 0.0),
            Point::new(10.0, 4.0),
        ))
    }

    #[test]
    fn a_start_just_inside_the_inflation_leaves_it_by_the_shortest_way() {
        let graph = floor();
        let start = Point::new(4.02, 2.0); // 2 cm inside the case's band
        let goal = Point::new(8.0, 2.0);
        let Query::Path(path, cost) = query(&graph, &start, &goal) else {
            panic!("no path");
        };
        assert_eq!(path[0], start);
        let exit = path[1];
        assert!(graph.space.containing(&exit, None).is_none(), "{exit:?}");
        assert!((exit - start).norm() <= 0.0225 + 0.0011, "{exit:?}");
        assert!(
            exit.x < 4.0,
            "out the near side, not through the case: {exit:?}"
        );
        let length: f64 = path.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        assert!((length - cost).abs() < 1e-9);
    }

    #[test]
    fn a_start_deeper_than_the_escape_is_blocked() {
        let graph = floor();
        let deep = Point::new(4.0 + START_ESCAPE_M + 0.01, 2.0);
        assert!(matches!(
            query(&graph, &deep, &Point::new(8.0, 2.0)),
            Query::StartBlocked(why) if why.contains("inside inflated obstacle")
        ));
        let outside = Point::new(-0.02, 2.0); // out of the free area, by 2 cm: escapes too
        assert!(matches!(
            query(&graph, &outside, &Point::new(1.0, 2.0)),
            Query::Path(..)
        ));
    }
}
