//! Echo for contract tests and the mesh benchmark.
//!
//! For every message of `proto/`, a sample on `roundtrip/<full name>/ping`
//! is decoded into its Rust type, encoded again and put on
//! `roundtrip/<full name>/pong`. For the benchmark, both at once (so its two
//! figures come from one process, interleaved): `bench/ping` ->
//! `bench/pong` as a `Pose2D` through the typed API, and `bench/raw/ping` ->
//! `bench/raw/pong` with plain Zenoh, no decoding (its baseline).
use std::sync::Arc;

use clap::Parser;
use guia_mesh::{MeshArgs, Node, Qos};
use guia_proto::common::v1::Pose2D;
use zenoh::Wait;

#[derive(Parser)]
struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
}

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let args = Args::parse();
    let node = Node::open("mesh_echo", &args.mesh)?;
    {
        let session = node.session().clone();
        let publisher = session
            .declare_publisher(node.key("bench/raw/pong"))
            .express(true)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .priority(zenoh::qos::Priority::InteractiveHigh)
            .wait()?;
        session
            .declare_subscriber(node.key("bench/raw/ping"))
            .callback(move |sample| {
                let _ = publisher.put(sample.payload().clone()).wait();
            })
            .background()
            .wait()?;
    }
    {
        let pong = Arc::new(node.publisher::<Pose2D>("bench/pong", Qos::Event)?);
        node.subscribe_with::<Pose2D, _>("bench/ping", move |pose| {
            let _ = pong.put(&pose);
        })?;
        for (name, reencode) in guia_proto::MESSAGES {
            let session = node.session().clone();
            let pong_key = node.key(&format!("roundtrip/{name}/pong"));
            let reencode = *reencode;
            let encoding = zenoh::bytes::Encoding::APPLICATION_PROTOBUF.with_schema(*name);
            session
                .clone()
                .declare_subscriber(node.key(&format!("roundtrip/{name}/ping")))
                .callback(move |sample| match reencode(&sample.payload().to_bytes()) {
                    Ok(bytes) => {
                        let _ = session
                            .put(pong_key.clone(), bytes)
                            .encoding(encoding.clone())
                            .wait();
                    }
                    Err(e) => {
                        tracing::warn!(key = %sample.key_expr(), error = %e, "does not decode")
                    }
                })
                .background()
                .wait()?;
        }
    }
    node.wait_for_shutdown()?;
    Ok(())
}
