//! The map service's state, transport-free: the loaded map, the tour file,
//! the safety distances, the kept local obstacles and a version that counts
//! every change. The mesh adapter ([`crate::service`]) only converts.

use std::path::{Path, PathBuf};

use crate::grid::{self, Grid, GridParams};
use crate::inflate::{self, Inflation};
use crate::local::{LocalObstacles, Sighting};
use crate::model::{self, Features, Map, Tour};
use crate::safety::{Change, Safety, SafetyError, Scope};
use crate::xml::{FileError, Warning};
use crate::Point;

/// The service's configuration (metres, cycles).
#[derive(Debug, Clone)]
pub struct Config {
    pub map_path: PathBuf,
    pub tour_path: Option<PathBuf>,
    pub robot_radius_m: f64,
    pub safety_m: f64,
    pub local_safety_m: f64,
    pub min_safety_m: f64,
    pub cell_m: f64,
    pub forget_cycles: u32,
}

/// A bad configuration value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("parameter --{name}={value}: {reason}")]
pub struct ConfigError {
    pub name: &'static str,
    pub value: String,
    pub reason: &'static str,
}

impl Config {
    /// Checks every number once, at start.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let checks: [(&'static str, f64, bool, &'static str); 5] = [
            (
                "robot-radius-m",
                self.robot_radius_m,
                self.robot_radius_m > 0.0,
                "must be > 0",
            ),
            (
                "safety-m",
                self.safety_m,
                self.safety_m >= 0.0,
                "must be >= 0",
            ),
            (
                "local-safety-m",
                self.local_safety_m,
                self.local_safety_m >= 0.0,
                "must be >= 0",
            ),
            (
                "min-safety-m",
                self.min_safety_m,
                self.min_safety_m >= 0.0,
                "must be >= 0",
            ),
            (
                "cell-m",
                self.cell_m,
                self.cell_m >= 0.01 && self.cell_m <= 10.0,
                "must be in [0.01, 10]",
            ),
        ];
        for (name, value, ok, reason) in checks {
            if !(ok && value.is_finite()) {
                return Err(ConfigError {
                    name,
                    value: value.to_string(),
                    reason,
                });
            }
        }
        if self.forget_cycles == 0 {
            return Err(ConfigError {
                name: "forget-cycles",
                value: "0".into(),
                reason: "must be >= 1",
            });
        }
        Ok(())
    }
}

/// Why the state changed (for `map/changed`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChangeReason {
    Reload,
    GlobalSafety,
    LocalSafety,
    LocalObstacles,
}

impl ChangeReason {
    pub fn as_str(self) -> &'static str {
        match self {
            ChangeReason::Reload => "reload",
            ChangeReason::GlobalSafety => "global_safety",
            ChangeReason::LocalSafety => "local_safety",
            ChangeReason::LocalObstacles => "local_obstacles",
        }
    }
}

/// Everything the service serves.
pub struct MapState {
    pub config: Config,
    pub map: Map,
    /// The map file's glass cases and beacons, replaced with `map` on a reload.
    pub features: Features,
    pub safety: Safety,
    pub locals: LocalObstacles,
    pub version: u64,
    grid_cache: Option<(u64, Grid)>,
}

impl MapState {
    /// Loads the map (and checks the tour, when configured). Refuses a broken map or tour.
    pub fn open(config: Config) -> Result<(Self, Vec<Warning>), FileError> {
        let loaded = model::load_map_features(&config.map_path)?;
        let mut warnings = loaded.warnings;
        let (map, features) = loaded.value;
        if let Some(tour) = &config.tour_path {
            warnings.extend(model::load_tour(tour, &map)?.warnings);
        }
        let safety = Safety::new(
            config.safety_m,
            config.local_safety_m,
            config.min_safety_m,
            config.robot_radius_m,
        );
        let locals = LocalObstacles::new(config.forget_cycles);
        Ok((
            MapState {
                config,
                map,
                features,
                safety,
                locals,
                version: 1,
                grid_cache: None,
            },
            warnings,
        ))
    }

    fn bump(&mut self) {
        self.version += 1;
        self.grid_cache = None;
    }

    /// Rereads the map file; on error the old map stays and the error is returned.
    pub fn reload(&mut self) -> Result<Vec<Warning>, FileError> {
        let loaded = model::load_map_features(&self.config.map_path)?;
        (self.map, self.features) = loaded.value;
        self.bump();
        Ok(loaded.warnings)
    }

    /// Reads the tour file (the configured one or `path`), validated against the map.
    pub fn tour(&self, path: Option<&Path>) -> Result<model::Loaded<Tour>, FileError> {
        let path = match (path, &self.config.tour_path) {
            (Some(p), _) => p,
            (None, Some(p)) => p.as_path(),
            (None, None) => {
                return Err(FileError {
                    file: String::new(),
                    line: 0,
                    element: "guia".into(),
                    message: "no tour file is configured (--tour)".into(),
                })
            }
        };
        model::load_tour(path, &self.map)
    }

    /// Inflated obstacles; zero radius/safety take the current values.
    pub fn inflated(&self, radius_m: f64, safety_m: f64, include_local: bool) -> Inflation {
        let r = if radius_m > 0.0 {
            radius_m
        } else {
            self.config.robot_radius_m
        };
        let s = if safety_m > 0.0 {
            safety_m
        } else {
            self.safety.global_m
        };
        let circles = if include_local {
            self.locals.circles()
        } else {
            Vec::new()
        };
        inflate::inflate(&self.map, &circles, r, s)
    }

    /// The grid (whole or a window); `cell_m` 0 takes the configured cell.
    pub fn grid(&mut self, cell_m: f64, window: Option<(Point, f64)>) -> Grid {
        let cell = if cell_m > 0.0 {
            cell_m
        } else {
            self.config.cell_m
        };
        let params = GridParams {
            cell_m: cell,
            robot_radius_m: self.config.robot_radius_m,
            global_safety_m: self.safety.global_m,
            local_safety_m: self.safety.local_m,
        };
        let circles = self.locals.circles();
        if window.is_some() || cell != self.config.cell_m {
            return grid::rasterize(&self.map, &circles, &params, window);
        }
        if let Some((v, g)) = &self.grid_cache {
            if *v == self.version {
                return g.clone();
            }
        }
        let g = grid::rasterize(&self.map, &circles, &params, None);
        self.grid_cache = Some((self.version, g.clone()));
        g
    }

    /// Changes a safety distance; returns whether the minimum clamped it.
    pub fn change_safety(&mut self, scope: Scope, change: Change) -> Result<bool, SafetyError> {
        let before = self.safety;
        let clamped = self.safety.apply(scope, change)?;
        if self.safety != before {
            self.bump();
        }
        Ok(clamped)
    }

    /// One forgetting cycle with the local planner's sightings; true when the set changed.
    pub fn insert_local(&mut self, sightings: &[Sighting]) -> bool {
        let changed = self.locals.update(sightings);
        if changed {
            self.bump();
        }
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "<mapa id=\"t\" ancho=\"1000\" alto=\"1000\" pxcm=\"1\" pared=\"0\">\n<obstaculos>\n<obstaculo vidrio=\"true\"><punto x=\"500\" y=\"500\"/><punto x=\"600\" y=\"500\"/><punto x=\"600\" y=\"600\"/></obstaculo>\n</obstaculos>\n<balizas><baliza id=\"b1\" x=\"10\" y=\"10\"/></balizas>\n</mapa>\n";

    fn config(map_path: PathBuf) -> Config {
        Config {
            map_path,
            tour_path: None,
            robot_radius_m: 0.2,
            safety_m: 0.6,
            local_safety_m: 0.6,
            min_safety_m: 0.04,
            cell_m: 0.1,
            forget_cycles: 3,
        }
    }

    #[test]
    fn a_bad_reload_keeps_the_old_map_and_its_features_whole() {
        let dir = std::env::temp_dir().join(format!("guia-map-state-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("map.xml");
        std::fs::write(&path, GOOD).unwrap();
        let (mut state, _) = MapState::open(config(path.clone())).unwrap();
        assert_eq!(state.features.glass, vec![true]);
        assert_eq!(state.features.beacons.len(), 1);
        let (map, features, version) = (state.map.clone(), state.features.clone(), state.version);
        // Good polygons, a good glass flag, then a beacon inside the obstacle:
        // nothing of it may be applied.
        let bad = GOOD
            .replace("vidrio=\"true\"", "vidrio=\"no\"")
            .replace("x=\"10\" y=\"10\"", "x=\"590\" y=\"520\"");
        std::fs::write(&path, bad).unwrap();
        let e = state.reload().unwrap_err();
        assert!(e.message.contains("inside the obstacle"), "{e}");
        assert_eq!(
            (&state.map, &state.features, state.version),
            (&map, &features, version)
        );
        std::fs::write(&path, GOOD.replace("vidrio=\"true\"", "vidrio=\"0\"")).unwrap();
        state.reload().unwrap();
        assert_eq!(state.features.glass, vec![false]);
        assert_eq!(state.version, version + 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
