//! The common transport flags, the same as Python's `guia_mesh.add_mesh_args`.

use std::path::PathBuf;

use crate::MeshError;

/// Flags every service takes (flatten into the service's own `clap::Parser`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct MeshArgs {
    /// Zenoh config file (JSON5).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Zenoh mode.
    #[arg(long, value_parser = ["peer", "client", "router"])]
    pub mode: Option<String>,
    /// Endpoint to connect to (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Endpoint to listen on (repeatable).
    #[arg(long)]
    pub listen: Vec<String>,
    /// Turn multicast scouting off.
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// Any Zenoh config key, `KEY:JSON5` (repeatable).
    #[arg(long)]
    pub cfg: Vec<String>,
    /// Keys live under `guia/<robot-id>/`.
    #[arg(long, default_value = "guia")]
    pub robot_id: String,
    /// `sim`: follow the simulator's `clock` key.
    #[arg(long, default_value = "wall", value_parser = ["wall", "sim"])]
    pub clock: String,
    /// Log level (debug, info, warning, error).
    #[arg(long, default_value = "info")]
    pub log_level: String,
}

impl MeshArgs {
    /// The Zenoh config: the file (if any), then the flags on top.
    pub fn zenoh_config(&self) -> Result<zenoh::Config, MeshError> {
        let mut config = match &self.config {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(|e| MeshError::Config(format!("{}: {e}", path.display())))?,
            None => zenoh::Config::default(),
        };
        let mut insert = |key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| MeshError::Config(format!("{key}={value}: {e}")))
        };
        // The same as the Python side, which needs it: no shared memory (our links are TCP).
        insert("transport/shared_memory/enabled", "false".into())?;
        if let Some(mode) = &self.mode {
            insert("mode", json_string(mode))?;
        }
        if !self.connect.is_empty() {
            insert("connect/endpoints", json_list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            insert("listen/endpoints", json_list(&self.listen))?;
        }
        if self.no_multicast_scouting {
            insert("scouting/multicast/enabled", "false".into())?;
        }
        for kv in &self.cfg {
            let (key, value) = kv
                .split_once(':')
                .filter(|(k, _)| !k.is_empty())
                .ok_or_else(|| MeshError::Config(format!("--cfg expects KEY:VALUE, got {kv:?}")))?;
            insert(key, value.to_string())?;
        }
        Ok(config)
    }
}

fn json_string(s: &str) -> String {
    serde_json::Value::String(s.to_string()).to_string()
}

fn json_list(items: &[String]) -> String {
    serde_json::Value::Array(
        items
            .iter()
            .map(|s| serde_json::Value::String(s.clone()))
            .collect(),
    )
    .to_string()
}
