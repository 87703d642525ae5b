//! The SIB container (normative description: `spec/SIB.md`).
//!
//! - [`decoder`]: the reference decoder — push-based streaming parser (nom), whole
//!   buffer, and into a caller's slice.
//! - [`model`]: an owned model of a file, read and written with binrw, with a
//!   canonical writer (one model, one byte sequence).
//! - [`format`]: constants, the validated [`FileHeader`], size formulas.
//! - [`error`] and [`limits`]: stable error codes and resource limits.
//! - [`predictive`]: SIB 1.1 coding mode 2 (models, rANS, reconstruction), shared by
//!   both readers and the encoder.
//!
//! ```
//! use sibap::container::{decode, DecoderOptions, FileHeader, Profile, Segment, SegmentBody, SibFile};
//! use sibap::motion::FrameRate;
//!
//! // Two DOFs, three frames, one dense segment: DOF 0 as a float column, DOF 1 indexed.
//! let header = FileHeader {
//!     version_minor: 0, profile: Profile::Generic, index_bits: 8,
//!     frame_rate: FrameRate::new(30, 1), frame_count: 3, source_dofs: 2,
//!     fdf: 1, segment_frames: 2, column_order: vec![0, 1], initial_pose: vec![0.0, 10.0],
//! };
//! let body = SegmentBody::Dense { floats: vec![0.5, 0.25], indices: vec![1, 0] };
//! let segment = Segment { first_frame: 1, rows: 2, anchor: None, table: vec![-1.0, 2.0], body };
//! let file = SibFile { header, skeleton: None, segments: vec![segment], ancillary: vec![] };
//! let bytes = file.write()?; // validated, canonical
//! let frames = decode(&bytes, DecoderOptions::default())?.frames;
//! assert_eq!(frames, [0.0, 10.0, 0.5, 12.0, 0.75, 11.0]);
//! # Ok::<(), sibap::container::SibError>(())
//! ```

pub mod decoder;
pub mod error;
pub mod format;
pub mod inspect;
mod kernels;
pub mod limits;
pub mod model;
pub mod predictive;
pub mod skel;
pub mod synth;

pub use decoder::{decode, decode_into, read_header, DecodeIntoError, Decoded, DecoderOptions, Event, Recovery, StreamDecoder};
pub use error::{ErrorCode, SibError};
pub use format::{CodingMode, FileHeader, Profile};
pub use limits::Limits;
pub use model::{AncillaryChunk, Segment, SegmentBody, SibFile};
