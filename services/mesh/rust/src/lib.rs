//! guia-mesh: the shared runtime of guia's Rust services.
//!
//! The same surface as Python's `guia_mesh` (CONTRIBUTING.md): the common
//! transport flags ([`MeshArgs`]), a [`Node`] with typed protobuf publish,
//! subscribe, query and queryable, a liveliness token per service, structured
//! logging and the mesh [`Clock`].

mod args;
mod clock;
pub mod keys;
mod node;

pub use args::MeshArgs;
pub use clock::Clock;
pub use node::{Declared, Node, Publisher, Qos, DECLARED_KEYS_ENV};

/// What can go wrong on the mesh.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("zenoh config: {0}")]
    Config(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("{key}: no reply within {timeout_s} s")]
    NoReply { key: String, timeout_s: f64 },
    #[error("{key}: {reason}")]
    Reply { key: String, reason: String },
    #[error("{key}: {reason}")]
    Decode { key: String, reason: String },
}

impl From<zenoh::Error> for MeshError {
    fn from(e: zenoh::Error) -> Self {
        MeshError::Zenoh(e.to_string())
    }
}

/// Decode `bytes` as `M`, checking the Zenoh encoding's schema when present.
pub fn decode<M: prost::Message + prost::Name + Default>(
    key: &str,
    bytes: &[u8],
    encoding: Option<&str>,
) -> Result<M, MeshError> {
    if let Some(enc) = encoding {
        let (base, schema) = enc.split_once(';').unwrap_or((enc, ""));
        if base != "application/protobuf" && base != "zenoh/bytes" {
            return Err(MeshError::Decode {
                key: key.into(),
                reason: format!(
                    "encoding {enc:?} is not protobuf (expected {})",
                    M::full_name()
                ),
            });
        }
        let expected = M::full_name();
        if !schema.is_empty() && schema != expected {
            return Err(MeshError::Decode {
                key: key.into(),
                reason: format!("message is a {schema}, expected {expected}"),
            });
        }
    }
    M::decode(bytes).map_err(|e| MeshError::Decode {
        key: key.into(),
        reason: format!("bytes do not decode as {}: {e}", M::full_name()),
    })
}

/// Install the structured logger (stderr) at `level`; safe to call twice.
pub fn init_logging(service: &str, level: &str) {
    let level = match level {
        "warning" => "warn",
        other => other,
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(format!("{level},zenoh=warn")));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
    tracing::info!(service, "logging at {level}");
}
