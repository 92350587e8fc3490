//! Takes: crash-safe recording, reading, export (glTF, CSV) and retargeting (being written).
