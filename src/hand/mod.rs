//! Animated hands: morphologies, rigs (procedural or glTF skins), and IK from the compliant
//! fingertips (§4.5). IK runs on snapshot consumers (render, recorder), never on the RT thread.

pub mod rig;
