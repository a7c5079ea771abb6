//! `guia-localizer`: parse the flags, join the mesh, run the filter.
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod convert;
mod node;
mod params;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    match node::run(node::Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("guia-localizer: {e}");
            ExitCode::FAILURE
        }
    }
}
