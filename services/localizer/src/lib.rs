//! `guia-localizer`: Monte-Carlo localization of the museum robot on the
//! map's geometry, from odometry, its ring of range sensors and, optionally,
//! range beacons. A plain algorithm library: domain types in and out, no
//! transport (the service binary is `node/`).
//!
//! # Data flow
//!
//! - **Map** ([`MapGeometry`]) → [`field`]: an occupancy grid and its
//!   Euclidean distance field, built by [`Localizer::new`] and
//!   [`Localizer::set_map`].
//! - **Odometry** ([`Pose`] in the odom frame) → [`Localizer::predict`]:
//!   the [`motion`] model moves the particles once the robot has moved
//!   enough, and marks a sensor update due.
//! - **Scans** ([`Beam`]s) → [`Localizer::update_ranges`]: the [`sensor`]
//!   beam model weighs each particle (expected ranges by sphere tracing on
//!   the field), leaving out readings that look like visitors; **beacons**
//!   ([`BeaconReading`]) → [`Localizer::update_beacons`] ([`beacons`]).
//! - The [`filter`] resamples (low-variance, KLD-sampling particle count,
//!   augmented-MCL random injection), tracks the match score to switch
//!   [`Mode`]s (Tracking → Relocalizing when lost, back when converged), and
//!   gives the [`Estimate`] (main cluster's mean and covariance) and
//!   [`Localizer::map_from_odom`].
//!
//! Every number is a field of [`Params`]. The filter is deterministic for a
//! given seed (ChaCha RNG) and input.

#![warn(missing_docs)]
// Tests may unwrap: a panic there is a failed test, which is the point.
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod beacons;
mod calib;
pub mod field;
pub mod filter;
pub mod motion;
pub mod params;
pub mod pose;
pub mod sensor;

pub use beacons::BeaconReading;
pub use field::{DistanceField, MapGeometry};
pub use filter::{Estimate, Localizer, Mode, Particle, UpdateReport};
pub use motion::OdomCalibration;
pub use params::{Params, RayCast};
pub use pose::Pose;
pub use sensor::Beam;

/// Why a localizer could not be made or given a map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocalizerError {
    /// A parameter is out of range; the message names it.
    #[error("bad parameter: {0}")]
    BadParam(String),
    /// The map's geometry is unusable; the message says why.
    #[error("bad map: {0}")]
    BadMap(String),
    /// No cell of the map is free for a robot of this radius.
    #[error("the map has no free space for a robot of radius {radius_m} m")]
    NoFreeSpace {
        /// The robot radius asked for, metres.
        radius_m: f64,
    },
}
