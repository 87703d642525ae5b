//! The SIB container (being written).
