//! guia-map: the map model (seed "LectorMapa").
//!
//! The model ([`geom`], [`model`], [`inflate`], [`grid`], [`safety`],
//! [`local`], [`state`]) is plain Rust over metres and never touches the
//! transport; the `guia-map` binary (package `guia-map-node`, in `node/`)
//! converts protobuf messages and talks to the mesh.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod geom;
pub mod grid;
pub mod inflate;
pub mod local;
pub mod model;
pub mod safety;
pub mod state;
pub mod xml;

pub use geom::Point;
pub use inflate::{inflate, Circle, InflatedPolygon, Inflation};
pub use model::{
    load_map, load_map_features, load_tour, Beacon, Features, Map, Obstacle, ObstacleKind, Tour,
    TourGoal,
};
pub use xml::{FileError, Warning};
