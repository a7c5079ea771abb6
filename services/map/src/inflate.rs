//! Conservative inflation of the obstacles by robot radius + safety distance
//! (the seed's "engrosado" + "seguridad", 4.3.4.5): each obstacle is split
//! into convex pieces and each piece grown by the distance, so the union of
//! the results contains every point closer than that to an obstacle.
//! Inflations may overlap; the planner copes.

use crate::geom::{self, Point};
use crate::model::{Map, ObstacleKind};

/// Added to every inflation so rounding never leaves a planned path a hair
/// closer than the distance it reports (metres).
pub const INFLATE_MARGIN_M: f64 = 1e-6;

/// One convex inflated piece, counter-clockwise.
#[derive(Debug, Clone, PartialEq)]
pub struct InflatedPolygon {
    pub points: Vec<Point>,
    /// The exhibit id, when the piece comes from an `objetivo`.
    pub id: String,
    pub kind: ObstacleKind,
}

/// The configuration space for one radius + safety distance.
#[derive(Debug, Clone, PartialEq)]
pub struct Inflation {
    pub radius_m: f64,
    pub safety_m: f64,
    pub polygons: Vec<InflatedPolygon>,
    /// Free bounds: the map rectangle shrunk by wall band + radius + safety
    /// (`lo` > `hi` on an axis when nothing is free).
    pub free_lo: Point,
    pub free_hi: Point,
}

impl Inflation {
    /// True when p is inside the free bounds (closed).
    pub fn in_bounds(&self, p: &Point) -> bool {
        p.x >= self.free_lo.x
            && p.x <= self.free_hi.x
            && p.y >= self.free_lo.y
            && p.y <= self.free_hi.y
    }

    /// The free bounds as a counter-clockwise rectangle.
    pub fn bounds_polygon(&self) -> Vec<Point> {
        let (lo, hi) = (self.free_lo, self.free_hi);
        vec![lo, Point::new(hi.x, lo.y), hi, Point::new(lo.x, hi.y)]
    }
}

/// A circular obstacle (sensed), metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    pub center: Point,
    pub radius_m: f64,
}

/// Sides of the polygon that stands for a sensed circle (circumscribed).
pub const CIRCLE_SIDES: usize = 8;

/// Inflates the map's obstacles (and optional circles) by `radius_m + safety_m`.
pub fn inflate(map: &Map, circles: &[Circle], radius_m: f64, safety_m: f64) -> Inflation {
    let d = radius_m + safety_m + INFLATE_MARGIN_M;
    let mut polygons = Vec::new();
    for o in &map.obstacles {
        for piece in geom::convex_pieces(&o.points) {
            polygons.push(InflatedPolygon {
                points: geom::inflate_convex(&piece, d),
                id: o.id.clone(),
                kind: o.kind,
            });
        }
    }
    for c in circles {
        let outline = geom::circumscribed_polygon(&c.center, c.radius_m, CIRCLE_SIDES);
        polygons.push(InflatedPolygon {
            points: geom::inflate_convex(&outline, d),
            id: String::new(),
            kind: ObstacleKind::Local,
        });
    }
    let edge = map.wall_m + d;
    Inflation {
        radius_m,
        safety_m,
        polygons,
        free_lo: Point::new(edge, edge),
        free_hi: Point::new(map.width_m - edge, map.height_m - edge),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::parse_map;

    #[test]
    fn planta3_gap_closes_at_the_seed_default() {
        let text = "<mapa id=\"planta3\" ancho=\"6000\" alto=\"2000\" pxcm=\"10\" pared=\"0\">\n<obstaculos><obstaculo><punto x=\"800\" y=\"500\"/><punto x=\"5200\" y=\"500\"/><punto x=\"5200\" y=\"1500\"/><punto x=\"800\" y=\"1500\"/></obstaculo></obstaculos></mapa>";
        let map = parse_map(text, "planta3.xml").unwrap().value;
        let inf = inflate(&map, &[], 0.20, 0.60);
        // The table's inflation reaches y = 0.5 - 0.8 < 0: below the free bound at y = 0.8.
        let lowest = inf.polygons[0]
            .points
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min);
        assert!(lowest < inf.free_lo.y);
        let narrow = inflate(&map, &[], 0.20, 0.04);
        let lowest = narrow.polygons[0]
            .points
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min);
        assert!(
            lowest > narrow.free_lo.y,
            "0.24 m each side fits in the 0.50 m gap"
        );
    }
}
