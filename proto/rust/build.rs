//! Generates the Rust types of every `.proto` under `proto/guia` into
//! `OUT_DIR` with prost. `protoc` comes from the `protoc-bin-vendored`
//! crate, so a fresh machine needs nothing preinstalled.
use std::path::{Path, PathBuf};

fn collect(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        if path.is_dir() {
            collect(&path, out)?;
        } else if path.extension().is_some_and(|e| e == "proto") {
            out.push(path);
        }
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut protos = Vec::new();
    collect(&root.join("guia"), &mut protos)?;
    protos.sort();
    for p in &protos {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    let protoc = protoc_bin_vendored::protoc_bin_path()?;
    let mut config = prost_build::Config::new();
    config.protoc_executable(protoc);
    // `prost::Name` gives each message its full name: the Zenoh encoding schema.
    config.enable_type_names();
    config.compile_protos(&protos, &[root])?;
    Ok(())
}
