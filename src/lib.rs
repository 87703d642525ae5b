//! # sibap — the SIB skeletal-animation container
//!
//! The format crate of SIB (`spec/SIB.md`), a compressed container for joint-angle
//! streams (MPEG-4 body animation parameters, motion capture) built on the
//! *BAP-Indexing* and *BAP-Sparsing* coding of Chattopadhyay, Bhandarkar and Li (IEEE
//! Trans. Multimedia, 2007), with SIB 1.1's predictive segments, SIB 1.2's masked
//! initial pose ([`FileHeader::pose_masked`]) and SIB 1.3's sorted columns
//! ([`FileHeader::columns_sorted`]), SIB 1.4's prefix-coded segments and SIB 1.5's
//! [`compact`] container for files of a few dozen bytes.
//!
//! This crate reads, checks and writes SIB bytes and nothing else: it knows no motion
//! file format and holds no encoder (those are the workspace's `sibap-motion` and
//! `sibap-encoder`). It is `#![no_std]` with `alloc`; the default `std` feature adds
//! `std::error::Error` and I/O conveniences.
//!
//! | module | what it holds |
//! |---|---|
//! | [`decoder`] | the reference decoder: a streaming parser (nom) the caller drives (pull: [`StreamDecoder::update`]; push: [`StreamDecoder::feed`]), whole-buffer and into-a-slice decoding |
//! | [`compact`] | SIB 1.5's compact container: a reader that expands it chunk by chunk into the reference decoder, and a writer (feature `binrw`) |
//! | [`model`] | an owned model of a file, read and written with binrw, with a canonical writer (feature `binrw`) |
//! | [`validator`] | a report of errors, warnings and infos, each with a stable code and byte offset (feature `binrw`) |
//! | [`format`] | constants, the validated [`FileHeader`], the size formulas of spec 10 |
//! | [`error`], [`limits`] | stable error codes (spec 9), resource limits (spec 8) |
//! | [`predictive`] | SIB 1.1 coding mode 2: models, rANS, reconstruction |
//! | [`skel`] | the `skel` chunk's skeleton model, parser and writer |
//! | [`conformance`] | the conformance manifest model and the core of its runner |
//!
//! Features: `std` (default), `binrw` (default: [`model`], [`validator`],
//! [`inspect`]), `serde` (default: `Serialize` on reports and the manifest model),
//! `simd` (opt-in AVX2 kernels, the crate's only `unsafe` code; the scalar path is the
//! reference).
//!
//! ## Decode a whole file
//!
//! ```
//! # fn main() -> Result<(), sibap::SibError> {
//! # let bytes = sibap::doc_example_file();
//! use sibap::{decode, DecoderOptions};
//! let decoded = decode(&bytes, DecoderOptions::default())?;
//! let h = &decoded.header;
//! assert_eq!(decoded.frames.len(), h.frame_count as usize * h.source_dofs as usize);
//! # Ok(()) }
//! ```
//!
//! ## Decode in pieces
//!
//! The caller feeds bytes as they arrive and a callback receives every event they
//! complete; the decoder holds at most one chunk plus the pose (spec 7.2).
//!
//! ```
//! # fn main() -> Result<(), sibap::SibError> {
//! # let bytes = sibap::doc_example_file();
//! use sibap::{DecoderOptions, Event, StreamDecoder};
//! let mut dec = StreamDecoder::new(DecoderOptions::default());
//! let mut frames = 0;
//! for piece in bytes.chunks(7) {
//!     dec.feed(piece, &mut |event| {
//!         if let Event::Frame { .. } = event {
//!             frames += 1;
//!         }
//!     })?;
//! }
//! dec.finish()?;
//! assert_eq!(frames, 3);
//! # Ok(()) }
//! ```
//!
//! ## Decode in pieces, pulling one unit of work at a time
//!
//! [`StreamDecoder::update`] returns after each unit of work (the header, one frame,
//! a skipped chunk, the end, ...) with the number of bytes it consumed, so the caller
//! drives the loop, needs no callback, and can stop at any frame.
//!
//! ```
//! # fn main() -> Result<(), sibap::SibError> {
//! # let bytes = sibap::doc_example_file();
//! use sibap::{DecoderOptions, Event, Progress, StreamDecoder};
//! let mut dec = StreamDecoder::new(DecoderOptions::default());
//! let mut last = Vec::new();
//! for piece in bytes.chunks(7) {
//!     let mut input = piece;
//!     loop {
//!         let (consumed, progress) = dec.update(input)?;
//!         input = &input[consumed..];
//!         match progress {
//!             Progress::NeedMore => break, // all of `piece` consumed
//!             Progress::Event(Event::Frame { values, .. }) => last = values.to_vec(),
//!             Progress::Event(_) => {}
//!         }
//!     }
//! }
//! dec.finish()?;
//! assert_eq!(last, [0.75, 11.0]);
//! # Ok(()) }
//! ```
//!
//! ## Decode into a caller's buffer
//!
//! ```
//! # fn main() -> Result<(), sibap::DecodeIntoError> {
//! # let bytes = sibap::doc_example_file();
//! use sibap::{decode_into, read_header, DecoderOptions};
//! let header = read_header(&bytes, &Default::default())?;
//! let mut out = vec![0f32; header.frame_count as usize * header.source_dofs as usize];
//! decode_into(&bytes, &mut out, DecoderOptions::default())?;
//! assert_eq!(out, [0.0, 10.0, 0.5, 12.0, 0.75, 11.0]);
//! # Ok(()) }
//! ```
//!
//! ## Validate with a report
//!
//! ```
//! # let bytes = sibap::doc_example_file();
//! let report = sibap::validator::validate(&bytes);
//! assert!(report.valid);
//! for issue in &report.issues {
//!     println!("{} {} at byte {}: {}", issue.severity.name(), issue.code, issue.offset, issue.message);
//! }
//! ```
//!
//! ## Write a file as a third-party encoder would
//!
//! Two DOFs, three frames, one dense segment: DOF 0 as a float column, DOF 1 indexed.
//! [`SibFile::write`] checks every rule of the spec before it writes.
//!
//! ```
//! use sibap::{decode, DecoderOptions, FileHeader, FrameRate, Profile, Segment, SegmentBody, SibFile};
//! let header = FileHeader {
//!     version_minor: 0, profile: Profile::Generic, columns_sorted: false, pose_masked: false, index_bits: 8,
//!     frame_rate: FrameRate::new(30, 1), frame_count: 3, source_dofs: 2,
//!     fdf: 1, segment_frames: 2, column_order: vec![0, 1], initial_pose: vec![0.0, 10.0],
//! };
//! let body = SegmentBody::Dense { floats: vec![0.5, 0.25], indices: vec![1, 0] };
//! let segment = Segment { first_frame: 1, rows: 2, anchor: None, table: vec![-1.0, 2.0], body };
//! let file = SibFile { header, skeleton: None, segments: vec![segment], ancillary: vec![] };
//! let bytes = file.write()?; // validated, canonical
//! let frames = decode(&bytes, DecoderOptions::default())?.frames;
//! assert_eq!(frames, [0.0, 10.0, 0.5, 12.0, 0.75, 11.0]);
//! # Ok::<(), sibap::SibError>(())
//! ```

#![no_std]
#![deny(missing_docs)]
// The crate docs link to the modules behind the `binrw` feature.
#![cfg_attr(not(feature = "binrw"), allow(rustdoc::broken_intra_doc_links))]
#![cfg_attr(not(feature = "simd"), forbid(unsafe_code))]

extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

/// What `std`'s prelude would give every module, from `alloc`.
mod prelude {
    pub(crate) use alloc::boxed::Box;
    pub(crate) use alloc::format;
    pub(crate) use alloc::string::{String, ToString};
    pub(crate) use alloc::vec;
    pub(crate) use alloc::vec::Vec;
}

pub mod compact;
pub mod conformance;
pub mod decoder;
pub mod error;
pub mod format;
#[cfg(feature = "binrw")]
pub mod inspect;
#[cfg(all(feature = "simd", target_arch = "x86_64"))]
mod kernels;
pub mod limits;
#[cfg(feature = "binrw")]
pub mod model;
// The model reader's own skel parser and rANS decoder, written from the spec (issue 16).
#[cfg(feature = "binrw")]
mod model_rans;
// The model reader's own compact-file reader (spec 14), written from the spec.
#[cfg(feature = "binrw")]
mod model_compact;
// The model reader's own mode-3 (prefix code) stream reader, written from the spec.
#[cfg(feature = "binrw")]
mod model_prefix;
#[cfg(feature = "binrw")]
mod model_skel;
pub mod predictive;
pub mod prefix;
pub mod skel;
#[cfg(feature = "binrw")]
pub mod validator;

pub use decoder::{decode, decode_into, read_header, DecodeIntoError, Decoded, DecodedInto, DecoderOptions, Event, Progress, Recovery, StreamDecoder};
pub use error::{ErrorCode, SibError};
pub use format::{CodingMode, FileHeader, FrameRate, Profile};
pub use limits::Limits;
#[cfg(feature = "binrw")]
pub use model::{AncillaryChunk, Segment, SegmentBody, SibFile};
pub use skel::Skeleton;

/// Decode a whole file of either container (spec 14.1): a compact file (SIB 1.5,
/// [`compact::decode`]) when it begins with the compact magic, else a SIB 1.x file
/// ([`decode`]).
pub fn decode_any(bytes: &[u8], opts: DecoderOptions) -> Result<Decoded, SibError> {
    if compact::is_compact(bytes) {
        compact::decode(bytes, opts)
    } else {
        decode(bytes, opts)
    }
}

/// The validated header of a file of either container ([`compact::read_header`] or
/// [`read_header`]).
pub fn read_header_any(bytes: &[u8], limits: &Limits) -> Result<FileHeader, SibError> {
    if compact::is_compact(bytes) {
        compact::read_header(bytes, limits)
    } else {
        read_header(bytes, limits)
    }
}

/// The file of the crate-level examples (two DOFs, three frames, one dense segment),
/// written byte by byte from the spec's layout tables.
#[doc(hidden)]
pub fn doc_example_file() -> alloc::vec::Vec<u8> {
    use alloc::vec::Vec;
    fn chunk(out: &mut Vec<u8>, ty: &[u8; 4], payload: &[u8]) {
        out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
        out.extend_from_slice(ty);
        out.extend_from_slice(payload);
        let mut h = crc32fast::Hasher::new();
        h.update(ty);
        h.update(payload);
        out.extend_from_slice(&h.finalize().to_le_bytes());
    }
    let mut head = Vec::new();
    head.extend_from_slice(&[1, 0, 0, 8]); // version 1.0, generic profile, b = 8
    head.extend_from_slice(&30u32.to_le_bytes()); // 30/1 fps
    head.extend_from_slice(&1u32.to_le_bytes());
    head.extend_from_slice(&3u32.to_le_bytes()); // n = 3
    head.extend_from_slice(&2u16.to_le_bytes()); // M = 2
    head.extend_from_slice(&2u16.to_le_bytes()); // m = 2
    head.extend_from_slice(&1u16.to_le_bytes()); // F = 1
    head.extend_from_slice(&2u16.to_le_bytes()); // n_d = 2
    head.push(0b11); // DOF mask
    head.extend_from_slice(&[0, 0, 1, 0]); // column order
    for v in [0.0f32, 10.0] {
        head.extend_from_slice(&v.to_le_bytes());
    }
    let mut segm = Vec::new();
    segm.extend_from_slice(&1u32.to_le_bytes()); // first_frame
    segm.extend_from_slice(&2u16.to_le_bytes()); // rows
    segm.push(0); // dense
    segm.push(0); // no anchor
    segm.extend_from_slice(&2u32.to_le_bytes()); // table_len
    for v in [-1.0f32, 2.0] {
        segm.extend_from_slice(&v.to_le_bytes());
    }
    for (f, i) in [(0.5f32, 1u8), (0.25, 0)] {
        segm.extend_from_slice(&f.to_le_bytes());
        segm.push(i);
    }
    let mut out = alloc::vec![0x8A, b'S', b'I', b'B', 0x0D, 0x0A, 0x1A, 0x0A];
    chunk(&mut out, b"HEAD", &head);
    chunk(&mut out, b"SEGM", &segm);
    chunk(&mut out, b"DONE", &[]);
    out
}
