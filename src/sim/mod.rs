//! The simulated world: scenes (TOML) and rapier3d rigid bodies (being written).
