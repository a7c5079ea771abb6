//! `guia-plan`: the offline planning CLI (see `guia_global_planner::cli`).
use clap::Parser;

fn main() {
    let args = guia_global_planner::cli::Args::parse();
    std::process::exit(guia_global_planner::cli::run(args));
}
