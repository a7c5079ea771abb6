//! The map and the tour in metres, and their loaders from the seed's XML.
//! Only this module knows the file units (`pxcm` map units per centimetre,
//! `pared` in centimetres); everything it returns is in metres.

use std::path::Path;

use crate::geom::{self, Point};
use crate::xml::{self, Element, FileError, Warning};

/// What kind of obstacle a polygon is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleKind {
    /// An `obstaculo` of the map file.
    Static,
    /// An `objetivo` of the map file: an exhibit case with an id.
    Exhibit,
    /// Sensed by the local planner; fades unless seen again.
    Local,
}

/// One obstacle polygon (metres, simple, counter-clockwise).
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    pub points: Vec<Point>,
    pub kind: ObstacleKind,
    /// The `objetivo` id (exhibits), else empty.
    pub id: String,
    /// Line of the element in the map file (0 when not from a file).
    pub line: usize,
}

/// The map: extent, wall band and obstacles, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    pub id: String,
    pub width_m: f64,
    pub height_m: f64,
    /// Wall band inside the map border (the seed's `pared`).
    pub wall_m: f64,
    /// Map units per metre (from `pxcm`), to read the tour file.
    pub units_per_m: f64,
    pub source_path: String,
    pub obstacles: Vec<Obstacle>,
}

/// A range beacon at a known place (`<baliza id x y/>`), metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Beacon {
    pub id: String,
    pub position: Point,
    /// Line of the element in the map file.
    pub line: usize,
}

/// What the map file says beyond the seed's polygons, our additive
/// extension: which obstacles are glass cases (`vidrio="true"`) and the
/// range beacons (`<balizas>`). Kept beside [`Map`], which the planners use
/// as it was: a glass case is an obstacle like any other to them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Features {
    /// One flag per [`Map::obstacles`], in the same order.
    pub glass: Vec<bool>,
    pub beacons: Vec<Beacon>,
}

impl Features {
    /// Whether obstacle `index` of the map is a glass case.
    pub fn is_glass(&self, index: usize) -> bool {
        self.glass.get(index).copied().unwrap_or(false)
    }
}

/// One goal of a tour.
#[derive(Debug, Clone, PartialEq)]
pub struct TourGoal {
    pub id: String,
    pub position: Point,
    pub sound_id: String,
    pub kind: String,
    pub action_time_s: f64,
    pub leave_time_s: f64,
    pub line: usize,
}

/// A tour: goals in visiting order.
#[derive(Debug, Clone, PartialEq)]
pub struct Tour {
    pub id: String,
    pub goals: Vec<TourGoal>,
    pub source_path: String,
}

/// A loaded value and the warnings its file raised.
#[derive(Debug, Clone)]
pub struct Loaded<T> {
    pub value: T,
    pub warnings: Vec<Warning>,
}

/// Reads and decodes a map, tour or sounds file (its declared encoding).
pub fn read(path: &Path) -> Result<String, FileError> {
    let bytes = std::fs::read(path).map_err(|e| FileError {
        file: path.display().to_string(),
        line: 0,
        element: "file".into(),
        message: format!("cannot read: {e}"),
    })?;
    xml::decode(&bytes, &path.display().to_string())
}

/// Loads and validates a map file.
pub fn load_map(path: &Path) -> Result<Loaded<Map>, FileError> {
    let text = read(path)?;
    parse_map(&text, &path.display().to_string())
}

/// Loads and validates a map file with its glass cases and beacons.
pub fn load_map_features(path: &Path) -> Result<Loaded<(Map, Features)>, FileError> {
    let text = read(path)?;
    parse_map_features(&text, &path.display().to_string())
}

/// Parses and validates map XML; `file` names it in errors.
pub fn parse_map(text: &str, file: &str) -> Result<Loaded<Map>, FileError> {
    let loaded = parse_map_features(text, file)?;
    Ok(Loaded {
        value: loaded.value.0,
        warnings: loaded.warnings,
    })
}

/// Parses and validates map XML, its glass cases and beacons included.
pub fn parse_map_features(text: &str, file: &str) -> Result<Loaded<(Map, Features)>, FileError> {
    let root = xml::parse(text, file)?;
    let mut warnings = Vec::new();
    if root.name != "mapa" {
        return Err(root.fail(file, "the root element must be <mapa>"));
    }
    root.unknown_attrs(
        &["id", "ruta", "ancho", "alto", "pxcm", "pared"],
        file,
        &mut warnings,
    );
    let pxcm = root.number("pxcm", file)?;
    if pxcm <= 0.0 {
        return Err(root.fail(file, format!("`pxcm`=\"{pxcm}\" must be > 0")));
    }
    let units_per_m = pxcm * 100.0;
    let width_m = root.number("ancho", file)? / units_per_m;
    let height_m = root.number("alto", file)? / units_per_m;
    let wall_m = root.number_or("pared", 0.0, file)? / 100.0;
    if width_m <= 0.0 || height_m <= 0.0 {
        return Err(root.fail(file, "`ancho` and `alto` must be > 0"));
    }
    if wall_m < 0.0 || 2.0 * wall_m >= width_m.min(height_m) {
        return Err(root.fail(
            file,
            format!("`pared` ({wall_m} m) must be >= 0 and leave room inside the map"),
        ));
    }
    let mut map = Map {
        id: root.attr("id").unwrap_or("").to_string(),
        width_m,
        height_m,
        wall_m,
        units_per_m,
        source_path: file.to_string(),
        obstacles: Vec::new(),
    };
    let mut features = Features::default();
    let mut beacon_items = Vec::new();
    for section in &root.children {
        let (child_name, kind) = match section.name.as_str() {
            "objetivos" => ("objetivo", ObstacleKind::Exhibit),
            "obstaculos" => ("obstaculo", ObstacleKind::Static),
            "balizas" => {
                section.unknown_attrs(&[], file, &mut warnings);
                for item in &section.children {
                    if item.name == "baliza" {
                        beacon_items.push(item);
                    } else {
                        warnings.push(item.unknown("balizas", file));
                    }
                }
                continue;
            }
            _ => {
                warnings.push(section.unknown("mapa", file));
                continue;
            }
        };
        section.unknown_attrs(&[], file, &mut warnings);
        for item in &section.children {
            if item.name != child_name {
                warnings.push(item.unknown(&section.name, file));
                continue;
            }
            item.unknown_attrs(&["id", "vidrio"], file, &mut warnings);
            let glass = item.flag_or("vidrio", false, file)?;
            let obstacle = read_polygon(item, kind, &map, file, &mut warnings)?;
            map.obstacles.push(obstacle);
            features.glass.push(glass);
        }
    }
    // After every polygon, wherever <balizas> stands in the file.
    for item in beacon_items {
        let beacon = read_beacon(item, &map, file, &mut warnings)?;
        if let Some(first) = features.beacons.iter().find(|b| b.id == beacon.id) {
            return Err(item.fail(
                file,
                format!(
                    "duplicate beacon id \"{}\" (first at line {})",
                    beacon.id, first.line
                ),
            ));
        }
        features.beacons.push(beacon);
    }
    let mut ids: Vec<(&str, usize)> = Vec::new();
    for o in map
        .obstacles
        .iter()
        .filter(|o| o.kind == ObstacleKind::Exhibit)
    {
        if let Some((_, first)) = ids.iter().find(|(id, _)| *id == o.id) {
            return Err(FileError {
                file: file.to_string(),
                line: o.line,
                element: "objetivo".into(),
                message: format!("duplicate id \"{}\" (first at line {first})", o.id),
            });
        }
        ids.push((&o.id, o.line));
    }
    Ok(Loaded {
        value: (map, features),
        warnings,
    })
}

fn read_beacon(
    item: &Element,
    map: &Map,
    file: &str,
    warnings: &mut Vec<Warning>,
) -> Result<Beacon, FileError> {
    item.unknown_attrs(&["id", "x", "y"], file, warnings);
    let id = item
        .attr("id")
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .ok_or_else(|| item.fail(file, "a <baliza> needs an `id`"))?
        .to_string();
    let position = Point::new(
        item.number("x", file)? / map.units_per_m,
        item.number("y", file)? / map.units_per_m,
    );
    if position.x < 0.0 || position.y < 0.0 || position.x > map.width_m || position.y > map.height_m
    {
        return Err(item.fail(
            file,
            format!(
                "beacon \"{id}\" at ({:.3}, {:.3}) m is outside the map (0..{:.3} x 0..{:.3} m)",
                position.x, position.y, map.width_m, map.height_m
            ),
        ));
    }
    if let Some(o) = map
        .obstacles
        .iter()
        .find(|o| geom::point_in_polygon(&position, &o.points))
    {
        return Err(item.fail(
            file,
            format!(
                "beacon \"{id}\" at ({:.3}, {:.3}) m is inside {}",
                position.x,
                position.y,
                obstacle_name(o, map)
            ),
        ));
    }
    Ok(Beacon {
        id,
        position,
        line: item.line,
    })
}

/// How an error names an obstacle: the exhibit's id, or its line.
fn obstacle_name(o: &Obstacle, map: &Map) -> String {
    if o.id.is_empty() {
        format!("the obstacle at line {} of {}", o.line, map.source_path)
    } else {
        format!(
            "exhibit \"{}\" (line {} of {})",
            o.id, o.line, map.source_path
        )
    }
}

fn read_polygon(
    item: &Element,
    kind: ObstacleKind,
    map: &Map,
    file: &str,
    warnings: &mut Vec<Warning>,
) -> Result<Obstacle, FileError> {
    let id = item.attr("id").unwrap_or("").trim().to_string();
    if kind == ObstacleKind::Exhibit && id.is_empty() {
        return Err(item.fail(file, "an <objetivo> needs an `id`"));
    }
    let mut points = Vec::new();
    for p in &item.children {
        if p.name != "punto" {
            warnings.push(p.unknown(&item.name, file));
            continue;
        }
        p.unknown_attrs(&["x", "y"], file, warnings);
        let x = p.number("x", file)? / map.units_per_m;
        let y = p.number("y", file)? / map.units_per_m;
        if x < 0.0 || y < 0.0 || x > map.width_m || y > map.height_m {
            return Err(p.fail(
                file,
                format!(
                    "point ({x:.3}, {y:.3}) m is outside the map (0..{:.3} x 0..{:.3} m)",
                    map.width_m, map.height_m
                ),
            ));
        }
        points.push(Point::new(x, y));
    }
    let label = if id.is_empty() {
        String::new()
    } else {
        format!(" \"{id}\"")
    };
    if points.len() < 3 {
        return Err(item.fail(
            file,
            format!(
                "polygon{label} has {} point(s); at least 3 are needed",
                points.len()
            ),
        ));
    }
    if let Some((i, j)) = geom::first_self_intersection(&points) {
        return Err(item.fail(
            file,
            format!(
                "polygon{label} intersects itself: edge {}-{} crosses edge {}-{} (points \
                 numbered from 1 in file order)",
                i + 1,
                (i + 1) % points.len() + 1,
                j + 1,
                (j + 1) % points.len() + 1
            ),
        ));
    }
    if geom::signed_area(&points).abs() < 1e-6 {
        return Err(item.fail(file, format!("polygon{label} has no area")));
    }
    Ok(Obstacle {
        points: geom::to_ccw(&points),
        kind,
        id,
        line: item.line,
    })
}

/// Loads and validates a tour file against its map (units and obstacles).
pub fn load_tour(path: &Path, map: &Map) -> Result<Loaded<Tour>, FileError> {
    let text = read(path)?;
    parse_tour(&text, &path.display().to_string(), map)
}

/// Parses and validates tour XML against `map`.
pub fn parse_tour(text: &str, file: &str, map: &Map) -> Result<Loaded<Tour>, FileError> {
    let root = xml::parse(text, file)?;
    let mut warnings = Vec::new();
    if root.name != "guia" {
        return Err(root.fail(file, "the root element must be <guia>"));
    }
    root.unknown_attrs(&["id"], file, &mut warnings);
    let mut tour = Tour {
        id: root.attr("id").unwrap_or("").to_string(),
        goals: Vec::new(),
        source_path: file.to_string(),
    };
    for g in &root.children {
        if g.name != "objetivo" {
            warnings.push(g.unknown("guia", file));
            continue;
        }
        g.unknown_attrs(
            &[
                "id",
                "x",
                "y",
                "sonido",
                "tipo",
                "tiempo_accion",
                "tiempo_salida",
            ],
            file,
            &mut warnings,
        );
        let id = g
            .attr("id")
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .ok_or_else(|| g.fail(file, "missing attribute `id`"))?
            .to_string();
        let position = Point::new(
            g.number("x", file)? / map.units_per_m,
            g.number("y", file)? / map.units_per_m,
        );
        if position.x < 0.0
            || position.y < 0.0
            || position.x > map.width_m
            || position.y > map.height_m
        {
            return Err(g.fail(
                file,
                format!(
                    "goal \"{id}\" at ({:.3}, {:.3}) m is outside the map",
                    position.x, position.y
                ),
            ));
        }
        if let Some(o) = map
            .obstacles
            .iter()
            .find(|o| geom::point_in_polygon(&position, &o.points))
        {
            let what = obstacle_name(o, map);
            return Err(g.fail(
                file,
                format!(
                    "goal \"{id}\" at ({:.3}, {:.3}) m is inside {what}",
                    position.x, position.y
                ),
            ));
        }
        tour.goals.push(TourGoal {
            id,
            position,
            sound_id: g.attr("sonido").unwrap_or("").to_string(),
            kind: g.attr("tipo").unwrap_or("paso").to_string(),
            action_time_s: g.number_or("tiempo_accion", 0.0, file)?,
            leave_time_s: g.number_or("tiempo_salida", 0.0, file)?,
            line: g.line,
        });
    }
    Ok(Loaded {
        value: tour,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLANTA3: &str = r#"<?xml version="1.0" encoding="UTF-8" ?>
<mapa alto="2000" ancho="6000" id="planta3" pared="0"
pxcm="10" ruta="">
  <objetivos />
  <obstaculos>
  <obstaculo>
  <punto x="800" y="500" />
  <punto x="5200" y="500" />
  <punto x="5200" y="1500" />
  <punto x="800" y="1500" />
  </obstaculo>
  </obstaculos>
  </mapa>
"#;

    #[test]
    fn planta3_in_metres() {
        let m = parse_map(PLANTA3, "planta3.xml").unwrap().value;
        assert_eq!(m.id, "planta3");
        assert!((m.width_m - 6.0).abs() < 1e-12 && (m.height_m - 2.0).abs() < 1e-12);
        assert_eq!(m.obstacles.len(), 1);
        assert_eq!(m.obstacles[0].points[0], Point::new(0.8, 0.5));
        assert_eq!(m.obstacles[0].line, 6);
    }

    fn map_with(body: &str) -> Result<Loaded<Map>, FileError> {
        parse_map(
            &format!("<mapa id=\"t\" ancho=\"1000\" alto=\"1000\" pxcm=\"1\" pared=\"0\">\n{body}</mapa>\n"),
            "t.xml",
        )
    }

    #[test]
    fn bad_polygons_name_line_and_element() {
        let e = map_with("<obstaculos>\n<obstaculo><punto x=\"1\" y=\"1\"/><punto x=\"5\" y=\"1\"/></obstaculo>\n</obstaculos>\n").unwrap_err();
        assert_eq!((e.line, e.element.as_str()), (3, "obstaculo"));
        assert!(e.message.contains("at least 3"), "{e}");
        let bow = "<obstaculos>\n<obstaculo>\n<punto x=\"0\" y=\"0\"/><punto x=\"10\" y=\"10\"/><punto x=\"10\" y=\"0\"/><punto x=\"0\" y=\"10\"/></obstaculo>\n</obstaculos>\n";
        assert!(map_with(bow)
            .unwrap_err()
            .message
            .contains("intersects itself"));
        let out = "<obstaculos>\n<obstaculo>\n<punto x=\"0\" y=\"0\"/><punto x=\"2000\" y=\"0\"/><punto x=\"0\" y=\"10\"/></obstaculo>\n</obstaculos>\n";
        let e = map_with(out).unwrap_err();
        assert_eq!(e.element, "punto");
        assert!(e.message.contains("outside the map"), "{e}");
        let nan =
            "<obstaculos>\n<obstaculo>\n<punto x=\"a\" y=\"0\"/></obstaculo>\n</obstaculos>\n";
        assert!(map_with(nan).unwrap_err().message.contains("not a number"));
        let missing = "<obstaculos>\n<obstaculo>\n<punto y=\"0\"/></obstaculo>\n</obstaculos>\n";
        assert!(map_with(missing)
            .unwrap_err()
            .message
            .contains("missing attribute `x`"));
    }

    #[test]
    fn unknown_things_warn() {
        let l = map_with("<adornos/>\n<obstaculos color=\"red\">\n</obstaculos>\n").unwrap();
        assert_eq!(l.warnings.len(), 2, "{:?}", l.warnings);
        assert!(l.warnings[0].to_string().contains("t.xml:2: <adornos>"));
    }

    #[test]
    fn tour_goal_inside_an_obstacle_is_an_error() {
        let m = parse_map(PLANTA3, "planta3.xml").unwrap().value;
        let tour = "<guia id=\"r\">\n<objetivo id=\"a\" x=\"100\" y=\"100\" sonido=\"a\"/>\n<objetivo id=\"b\" x=\"1000\" y=\"1000\"/>\n</guia>";
        let e = parse_tour(tour, "tour.xml", &m).unwrap_err();
        assert_eq!((e.line, e.element.as_str()), (3, "objetivo"));
        assert!(e.message.contains("inside the obstacle at line 6"), "{e}");
        let ok = "<guia id=\"r\">\n<objetivo id=\"a\" x=\"100\" y=\"100\" sonido=\"a\" tiempo_accion=\"-2\"/>\n</guia>";
        let t = parse_tour(ok, "tour.xml", &m).unwrap().value;
        assert_eq!(t.goals[0].position, Point::new(0.1, 0.1));
        assert_eq!(t.goals[0].action_time_s, -2.0);
    }

    fn features_with(body: &str) -> Result<Loaded<(Map, Features)>, FileError> {
        parse_map_features(
            &format!("<mapa id=\"t\" ancho=\"1000\" alto=\"1000\" pxcm=\"1\" pared=\"0\">\n{body}</mapa>\n"),
            "t.xml",
        )
    }

    const CASES: &str = "<objetivos>\n<objetivo id=\"v1\" vidrio=\"Si\"><punto x=\"100\" y=\"100\"/><punto x=\"200\" y=\"100\"/><punto x=\"200\" y=\"200\"/></objetivo>\n<objetivo id=\"v2\"><punto x=\"300\" y=\"100\"/><punto x=\"400\" y=\"100\"/><punto x=\"400\" y=\"200\"/></objetivo>\n</objetivos>\n<obstaculos>\n<obstaculo vidrio=\"TRUE\"><punto x=\"500\" y=\"500\"/><punto x=\"600\" y=\"500\"/><punto x=\"600\" y=\"600\"/></obstaculo>\n<obstaculo vidrio=\"0\"><punto x=\"700\" y=\"700\"/><punto x=\"800\" y=\"700\"/><punto x=\"800\" y=\"800\"/></obstaculo>\n</obstaculos>\n";

    #[test]
    fn glass_cases_are_flagged_in_obstacle_order() {
        let l = features_with(CASES).unwrap();
        assert!(l.warnings.is_empty(), "{:?}", l.warnings);
        let (map, features) = l.value;
        assert_eq!(map.obstacles.len(), 4);
        assert_eq!(features.glass, vec![true, false, true, false]);
        assert!(features.is_glass(2) && !features.is_glass(3) && !features.is_glass(99));
        // The planners' view is the same map, glass or not.
        let plain = CASES
            .replace(" vidrio=\"Si\"", "")
            .replace(" vidrio=\"TRUE\"", "");
        assert_eq!(
            features_with(&plain).unwrap().value.0.obstacles,
            map.obstacles
        );
        assert_eq!(map_with(CASES).unwrap().value, map);
    }

    #[test]
    fn a_bad_glass_flag_names_line_and_element() {
        let bad = "<obstaculos>\n<obstaculo vidrio=\"quizas\"><punto x=\"500\" y=\"500\"/><punto x=\"600\" y=\"500\"/><punto x=\"600\" y=\"600\"/></obstaculo>\n</obstaculos>\n";
        let e = features_with(bad).unwrap_err();
        assert_eq!((e.line, e.element.as_str()), (3, "obstaculo"));
        assert!(e.message.contains("`vidrio`=\"quizas\""), "{e}");
    }

    #[test]
    fn beacons_in_metres_wherever_the_section_stands() {
        let body = format!(
            "<balizas>\n<baliza id=\"b1\" x=\"0\" y=\"0\"/>\n<baliza id=\"b2\" x=\"1000\" y=\"250\" color=\"red\"/>\n<nota/>\n</balizas>\n{CASES}"
        );
        let l = features_with(&body).unwrap();
        let beacons = &l.value.1.beacons;
        assert_eq!(beacons.len(), 2);
        assert_eq!(beacons[0].id, "b1");
        assert_eq!(beacons[1].position, Point::new(10.0, 2.5));
        assert_eq!(beacons[1].line, 4);
        // Unknown attribute and element: warnings, as everywhere.
        assert_eq!(l.warnings.len(), 2, "{:?}", l.warnings);
        assert_eq!(l.warnings[0].element, "nota");
        assert!(l.warnings[1].message.contains("`color`"));
        // A map without <balizas> has none.
        assert!(features_with(CASES).unwrap().value.1.beacons.is_empty());
    }

    #[test]
    fn bad_beacons_name_line_and_element() {
        let cases = [
            ("<baliza id=\"b1\" x=\"1001\" y=\"10\"/>", "outside the map"),
            ("<baliza id=\"b1\" x=\"10\" y=\"-1\"/>", "outside the map"),
            (
                "<baliza id=\"b1\" x=\"190\" y=\"120\"/>",
                "inside exhibit \"v1\" (line 3 of t.xml)",
            ),
            (
                "<baliza id=\"b1\" x=\"590\" y=\"520\"/>",
                "inside the obstacle at line 7",
            ),
            (
                "<baliza id=\"b1\" x=\"diez\" y=\"10\"/>",
                "`x`=\"diez\" is not a number",
            ),
            ("<baliza id=\"b1\" x=\"10\"/>", "missing attribute `y`"),
            ("<baliza x=\"10\" y=\"10\"/>", "needs an `id`"),
            ("<baliza id=\" \" x=\"10\" y=\"10\"/>", "needs an `id`"),
        ];
        for (beacon, message) in cases {
            let e =
                features_with(&format!("{CASES}<balizas>\n{beacon}\n</balizas>\n")).unwrap_err();
            assert_eq!(
                (e.line, e.element.as_str()),
                (11, "baliza"),
                "{beacon}: {e}"
            );
            assert!(e.message.contains(message), "{beacon}: {e}");
        }
        let twice = "<balizas>\n<baliza id=\"b1\" x=\"10\" y=\"10\"/>\n<baliza id=\"b1\" x=\"20\" y=\"10\"/>\n</balizas>\n";
        let e = features_with(twice).unwrap_err();
        assert_eq!((e.line, e.element.as_str()), (4, "baliza"));
        assert!(
            e.message
                .contains("duplicate beacon id \"b1\" (first at line 3)"),
            "{e}"
        );
    }
}
