//! Haptic devices (being written).
