# guia: `just` lists the recipes. Every recipe sets up what it needs.

set shell := ["bash", "-euo", "pipefail", "-c"]
set positional-arguments

venv := justfile_directory() / ".venv"
py := venv / "bin/python"
export CARGO_TARGET_DIR := env_var_or_default("CARGO_TARGET_DIR", justfile_directory() / "target")
export PATH := venv / "bin:" + env_var("PATH")

# List the recipes
default:
    @just --list --unsorted

# Make the venv, install the pinned Python deps, generate the protobuf code (idempotent)
setup:
    @bash tools/setup.sh

# Install the system packages some tests need (chromium, socat, espeak-ng, sox, ffmpeg, iproute2) if missing
system-deps:
    @bash tools/system-deps.sh

# Build the Rust services (debug, or `just build release`)
build profile="debug": setup
    cargo build --workspace {{ if profile == "release" { "--release" } else { "" } }}

# Run the whole test suite: lints, Rust tests, Python tests (unit, contract, integration, scenarios)
test: setup system-deps build lint
    cargo test --workspace --quiet
    # Whole tours (scenario) run after the rest, so the timing-sensitive tests
    # (serial line, reaction, watchdogs) never share the cores with them.
    if [ $# -gt 0 ]; then {{py}} -m pytest -q -n 2 "$@"; else \
        {{py}} -m pytest -q -n 2 -m "not scenario" && {{py}} -m pytest -q -n 2 -m scenario; fi

# Sim-to-real parity, full: 10 random halls of rotated cases and the museum, through the simulated base and the emulated PIC
parity: setup system-deps build
    mkdir -p out && rm -f out/parity.jsonl
    GUIA_PARITY_FULL=1 GUIA_PARITY_REPORT={{justfile_directory()}}/out/parity.jsonl \
        {{py}} -m pytest -q -n 2 -m scenario tests/scenarios/test_parity.py || status=$?; \
        {{py}} tests/scenarios/parity_table.py out/parity.jsonl; exit ${status:-0}

# Localization, full: museo and mapaEjemplo tours on 10 seeds (and odometry only, for comparison), the kidnapped robot on 10 seeds
localization: setup system-deps build
    mkdir -p out && rm -f out/localization.jsonl
    GUIA_LOCALIZATION_FULL=1 GUIA_LOCALIZATION_REPORT={{justfile_directory()}}/out/localization.jsonl \
        {{py}} -m pytest -q -n 2 -m scenario tests/scenarios/test_localization.py || status=$?; \
        {{py}} tests/scenarios/localization_table.py out/localization.jsonl; exit ${status:-0}

# Chaos, full: museo tours with 5 visitors, each service SIGKILLed while the robot drives (3 seeds each), a table per service
chaos *args: setup system-deps build
    {{py}} -m guia_scenario.chaos_suite "$@"

# Soak: tours back to back over the shipped maps, visitors and random obstacles, until N simulated km (just soak --km 20)
soak *args: setup system-deps build
    {{py}} -m guia_scenario.soak "$@"

# Lints: rustfmt, clippy -D warnings, ruff, mypy, no path that leaves the repository, no algorithm module importing the transport (tools/lint/layers.toml), key constants as proto/KEYS.md gives them
lint: setup
    cargo fmt --all --check
    cargo clippy --workspace --all-targets --quiet -- -D warnings
    {{py}} -m ruff check .
    {{py}} -m ruff format --check .
    {{py}} -m mypy --no-error-summary services tools
    {{py}} -m guia_lint.check_paths
    {{py}} -m guia_lint.check_layers
    {{py}} proto/keys.py --check

# Format Rust and Python in place
fmt: setup
    cargo fmt --all
    {{py}} -m ruff format .
    {{py}} -m ruff check --fix .

# Benchmarks: `just bench NAME` (mesh, idle, planner, local, localizer, sim, sound, serial, viewer) or all
bench *names: setup
    cargo build --workspace --release --quiet
    GUIA_PROFILE=release {{py}} -m guia_bench "$@"

# Plan offline on a map file: just plan --map M --from X,Y --to X,Y [--robot-radius-m R] [--safety-m S] [--min-safety-m S] [--reduce-percent P] [--max-replan N]
plan *args: setup
    cargo run --quiet --release -p guia-global-planner --bin guia-plan -- "$@"

# Run the launcher on a manifest: just launch deploy/sim.toml [--host robot|laptop]
launch *args: setup build
    {{py}} -m guia_launcher.main "$@"

# Run a simulated tour headless and write a JSON report (see tools/scenario/README.md)
scenario *args: setup build
    {{py}} -m guia_scenario.main "$@"

# The simulated guided tour of the museum floor, told as it goes, recorded to out/demo.rrd (--fast: 10x, --no-viewer)
demo *args: setup build
    {{py}} -m guia_scenario.main --demo "$@"

# The remote console (TUI): just console [--connect tcp/HOST:PORT]
console *args: setup
    {{py}} -m guia_console.main "$@"

# A seed-format map to Nav2's map_server files: just export-nav2 MAP.xml OUT_DIR [--resolution M] (map.yaml + map.pgm)
export-nav2 *args: setup
    {{py}} -m guia_nav2.main export "$@"

# A Nav2 occupancy map to a seed-format map: just import-nav2 map.yaml OUT.xml (contours traced and simplified)
import-nav2 *args: setup
    {{py}} -m guia_nav2.main import "$@"

# The map editor, served on localhost: just edit-map [PATH]
edit-map *args: setup
    {{py}} -m guia_map_editor.main "$@"

# Make a development CA, certificates and credentials for the wifi link (deploy/secrets/)
certs *args: setup
    {{py}} -m guia_launcher.certs "$@"
