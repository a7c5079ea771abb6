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

/// An entry of an A* open list: a min-heap on `f`, ties to the larger `g`
/// (deeper first). Also the coastal grid's (`crate::coastal`).
#[derive(PartialEq)]
pub(crate) struct Open<N> {
    pub f: f64,
    pub g: f64,
    pub node: N,
}

impl<N: PartialEq> Eq for Open<N> {}

impl<N: PartialEq> Ord for Open<N> {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .total_cmp(&self.f)
            .then_with(|| self.g.total_cmp(&other.g))
    }
}

impl<N: PartialEq> PartialOrd for Open<N> {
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

/// Shortest path from `start` to `goal` on the graph.
pub fn query(graph: &VisGraph, start: &Point, goal: &Point) -> Query {
    if let Some(why) = blocked_reason(graph, start) {
        return Query::StartBlocked(format!("start {why}"));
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
        let mut relax = |next: u32, len: f64, heap: &mut BinaryHeap<Open<u32>>| {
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
