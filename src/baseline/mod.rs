//! MPEG-4-style baseline codec (being written).
