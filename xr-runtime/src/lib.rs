//! graspxr headless OpenXR runtime.
//!
//! A `cdylib` the Khronos OpenXR loader loads through `XR_RUNTIME_JSON`: one simulated
//! HMD, hand-tracking joints and controllers driven by a TOML script
//! (`GRASPXR_XR_SCRIPT`), swapchains backed by Vulkan images on the app's own device,
//! and a record of what the app did (`GRASPXR_XR_OUT`: events.jsonl and PNG captures).
//! It is the test tool for graspxr's headset mode and a preview runtime for users without
//! a headset; it is not a compositor (see README.md for what is not simulated).
//!
//! The whole crate is an FFI zone (`unsafe_code` is allowed in its Cargo.toml); every
//! `unsafe` block states why it is sound, and every entry point runs inside
//! `ffi::guard` so that no panic crosses into C.

mod actions;
mod capture;
mod clock;
mod debug_utils;
mod dispatch;
mod events_log;
mod ffi;
mod frame;
mod hand_tracking;
mod hands;
mod instance;
mod negotiate;
mod paths;
mod pose;
mod script;
mod session;
mod spaces;
mod state;
mod swapchain;
mod views;
mod vulkan;

pub use negotiate::xrNegotiateLoaderRuntimeInterface;
