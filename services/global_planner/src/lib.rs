//! guia-global-planner (seed "Planificador"): a visibility graph over the
//! inflated polygons plus start and goal, searched with A*; replans with a
//! reduced safety distance when no path exists.
//!
//! [`visgraph`], [`search`] and [`planner`] are transport-free; [`cli`] is
//! the offline `guia-plan` tool. The mesh adapter is the
//! `guia-global-planner` binary (package `guia-global-planner-node`, in
//! `node/`).

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod cli;
pub mod coastal;
pub mod planner;
pub mod search;
pub mod visgraph;

pub use coastal::{Coastal, Landmarks};
pub use planner::{plan, plan_with, GraphCache, Outcome, PlanParams, Status};
pub use visgraph::{Space, VisGraph};
