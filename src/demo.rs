//! Built-in demo motion (being written).
