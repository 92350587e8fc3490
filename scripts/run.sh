#!/usr/bin/env bash
# The main job: installs what graspxr needs, builds it in release mode and runs the headless
# demo, `graspxr demo` (extra arguments are passed through, e.g. `--hand tripod --realtime`).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/deps.sh
graspxr_ensure_rust
graspxr_install_packages "${GRASPXR_BUILD_PACKAGES[@]}" "${GRASPXR_RUN_PACKAGES[@]}"
cargo build --release --locked
exec ./target/release/graspxr demo "$@"
