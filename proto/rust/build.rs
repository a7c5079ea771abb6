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
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    let fds_path = out.join("descriptors.bin");
    config.file_descriptor_set_path(&fds_path);
    config.compile_protos(&protos, &[root])?;
    write_registry(&fds_path, &out.join("registry.rs"))?;
    Ok(())
}

/// Writes `MESSAGES`: every top-level message's full name and a function
/// that decodes it into its Rust type and encodes it again (the contract
/// tests' echo uses it to prove both languages read the same bytes).
fn write_registry(fds_path: &Path, out: &Path) -> Result<(), Box<dyn std::error::Error>> {
    use prost::Message;
    let fds = prost_types::FileDescriptorSet::decode(std::fs::read(fds_path)?.as_slice())?;
    let mut rows = Vec::new();
    for file in &fds.file {
        let package = file.package();
        let module = package
            .strip_prefix("guia.")
            .unwrap_or(package)
            .replace('.', "::");
        for msg in &file.message_type {
            rows.push(format!(
                "    (\"{package}.{name}\", reencode::<crate::{module}::{name}>),",
                name = msg.name()
            ));
        }
    }
    rows.sort();
    let body = format!(
        "/// Every message of `proto/`: full name and decode-then-encode.\n\
         pub static MESSAGES: &[(&str, Reencode)] = &[\n{}\n];\n",
        rows.join("\n")
    );
    std::fs::write(out, body)?;
    Ok(())
}
