//! guia-global-planner (seed "Planificador"): a visibility graph over the
//! inflated polygons plus start and goal, searched with A*; replans with a
//! reduced safety distance when no path exists.
//!
//! [`visgraph`], [`search`] and [`planner`] are transport-free; [`service`]
//! is the mesh adapter and [`cli`] the offline `guia-plan` tool.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod cli;
pub mod planner;
pub mod search;
pub mod service;
pub mod visgraph;

pub use planner::{plan, GraphCache, Outcome, PlanParams, Status};
pub use visgraph::{Space, VisGraph};
