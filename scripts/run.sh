#!/usr/bin/env bash
# The main job: installs what graspxr needs, builds it in release mode and runs
# `graspxr bench` (extra arguments are passed through, e.g. `--json`).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/deps.sh
graspxr_ensure_rust
graspxr_install_packages "${GRASPXR_BUILD_PACKAGES[@]}"
cargo build --release --locked
exec ./target/release/graspxr bench "$@"
