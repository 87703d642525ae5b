//! The SIB encoder (being written).
