#!/usr/bin/env bash
# Installs the Debian/Ubuntu packages graspxr needs to build and test, idempotently.
# As root it runs apt-get; otherwise it prints the exact sudo line and stops.
# Sourced by scripts/run.sh and scripts/test.sh; later features add packages to the lists.
set -euo pipefail

# Build: a C toolchain for -sys crates and pkg-config; ALSA headers for kira's cpal backend.
GRASPXR_BUILD_PACKAGES=(gcc pkg-config libasound2-dev)
# What the main job (`graspxr demo`) uses at run time: the Vulkan loader and lavapipe (Mesa's
# CPU Vulkan driver) to render its frames, the Khronos validation layer so a debug build's
# frames are validated. On a machine with a GPU the vendor's driver is used instead of lavapipe.
GRASPXR_RUN_PACKAGES=(libvulkan1 mesa-vulkan-drivers vulkan-validationlayers)
# Tests: what the main job uses (the renderer's tests run on lavapipe with validation), plus:
# the desktop-window test runs the real window in Xvfb and injects input with xdotool.
# The headset mode's tests run the app's OpenXR path through the Khronos loader and its core
# validation layer against the project's own headless runtime (xr-runtime/).
GRASPXR_TEST_PACKAGES=("${GRASPXR_RUN_PACKAGES[@]}" xvfb xdotool
    libopenxr-loader1 openxr-layer-corevalidation)

graspxr_missing_packages() {
    local missing=()
    for p in "$@"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
    done
    echo "${missing[@]:-}"
}

graspxr_install_packages() {
    command -v dpkg-query >/dev/null 2>&1 || { echo "graspxr: not a Debian/Ubuntu system; install the equivalents of: $*" >&2; return 0; }
    local missing
    missing=$(graspxr_missing_packages "$@")
    [ -z "$missing" ] && return 0
    if [ "$(id -u)" -eq 0 ]; then
        echo "graspxr: installing $missing"
        DEBIAN_FRONTEND=noninteractive apt-get update -qq
        # shellcheck disable=SC2086
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing
    else
        echo "graspxr: missing system packages. Run:" >&2
        echo "  sudo apt-get install -y $missing" >&2
        exit 1
    fi
}

graspxr_ensure_rust() {
    command -v cargo >/dev/null 2>&1 || { echo "graspxr: cargo not found; install Rust with rustup (https://rustup.rs)" >&2; exit 1; }
    if command -v rustup >/dev/null 2>&1; then
        rustup component list --installed 2>/dev/null | grep -q '^clippy' || rustup component add clippy rustfmt >/dev/null 2>&1 || true
    fi
}

# The Khronos glTF-Validator (npm `gltf-validator`) for tests/export_glb_validates.rs,
# installed into tools/node_modules from tools/package.json. Idempotent: does nothing when
# it is already there. Without npm it prints what to install and continues; that test then
# fails with the same instruction rather than passing silently.
graspxr_install_gltf_validator() {
    [ -d tools/node_modules/gltf-validator ] && return 0
    if ! command -v npm >/dev/null 2>&1; then
        # Debian's Node.js runs the validator; install it like any other test package.
        graspxr_install_packages nodejs npm
    fi
    echo "graspxr: installing the glTF validator (npm install --prefix tools)"
    npm install --prefix tools --no-audit --no-fund --loglevel=error
}
