//! Research code behind `docs/results.md`: an MPEG-4-FBA-style baseline codec to
//! compare SIB against, and the evaluation that builds the comparison tables.
//! Not published; nothing in the format or encoder crates depends on it.

pub mod baseline;
pub mod evaluation;
pub mod prefix_mode;
