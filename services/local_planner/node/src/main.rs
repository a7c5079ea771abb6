//! `guia-local-planner`: parse the flags, join the mesh, run the planner.
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod convert;
mod frames;
mod node;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    match node::run(node::Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("guia-local-planner: {e}");
            ExitCode::FAILURE
        }
    }
}
