//! The SIB container (normative description: `spec/SIB.md`).
//!
//! - [`decoder`]: the reference decoder — push-based streaming parser (nom), whole
//!   buffer, and into a caller's slice.
//! - [`model`]: an owned model of a file, read and written with binrw, with a
//!   canonical writer (one model, one byte sequence).
//! - [`format`]: constants, the validated [`FileHeader`], size formulas.
//! - [`error`] and [`limits`]: stable error codes and resource limits.

pub mod decoder;
pub mod error;
pub mod format;
pub mod limits;
pub mod model;
pub mod skel;
pub mod synth;
pub mod inspect;

pub use decoder::{decode, decode_into, read_header, DecodeIntoError, Decoded, DecoderOptions, Event, Recovery, StreamDecoder};
pub use error::{ErrorCode, SibError};
pub use format::{CodingMode, FileHeader, Profile};
pub use limits::Limits;
pub use model::{AncillaryChunk, Segment, SegmentBody, SibFile};
