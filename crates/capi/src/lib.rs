//! # sibap-capi — the C ABI of the SIB format crate
//!
//! Every `extern "C"` function here is what `include/sibap.h` declares (the header is
//! generated from this file by cbindgen and checked by `tests/header.rs`). The rules
//! every function keeps:
//!
//! - **No panic crosses the boundary.** Each entry runs inside `catch_unwind`; a
//!   panic becomes `SIBAP_ERR_PANIC` (and poisons a decoder handle it happened in).
//! - **Every pointer is checked.** A NULL pointer argument is `SIBAP_ERR_NULL_ARGUMENT`
//!   (a data pointer may be NULL only with a length of 0); every error out-param
//!   `SibapError *err` may be NULL, when the caller does not want the details.
//! - **Lengths are checked** against the file's header (`SIBAP_ERR_BUFFER_SIZE`) and
//!   against what a slice can hold.
//! - **Ownership** is stated on each function: what the library allocates it frees,
//!   through the matching `sibap_free_*` / `sibap_decoder_free`; what the caller passes
//!   in stays the caller's and is not kept past the call.
//!
//! Status codes are `int32_t`: `SIBAP_OK` (0), `SIBAP_PENDING` (1, "nothing yet", not
//! an error) and negative errors. A file the format rejects is `SIBAP_ERR_INVALID_FILE`
//! with the spec's error code, its name and the byte offset in `SibapError`.
//!
//! See `docs/bindings-c.md`.

#![deny(unsafe_op_in_unsafe_fn)]

use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::OnceLock;

use sibap::{DecoderOptions, Event, FileHeader, SibError, StreamDecoder};

// ---------------------------------------------------------------------------------
// Status codes

/// Success.
pub const SIBAP_OK: i32 = 0;
/// Not an error: nothing is available yet (no header read yet, no frame queued).
pub const SIBAP_PENDING: i32 = 1;
/// The file is invalid: `SibapError` holds the spec's error code, name and byte offset.
pub const SIBAP_ERR_INVALID_FILE: i32 = -1;
/// A required pointer argument was NULL (or a data pointer NULL with a non-zero length).
pub const SIBAP_ERR_NULL_ARGUMENT: i32 = -2;
/// A caller's buffer has the wrong size, or a length is too large for memory.
pub const SIBAP_ERR_BUFFER_SIZE: i32 = -3;
/// The handle cannot do this now (e.g. it was poisoned by an earlier panic).
pub const SIBAP_ERR_STATE: i32 = -4;
/// The library panicked (a bug); the panic was caught at the boundary.
pub const SIBAP_ERR_PANIC: i32 = -5;

/// Bytes of `SibapError::code_name`, NUL included.
pub const SIBAP_CODE_NAME_LEN: usize = 32;
/// Bytes of `SibapError::message`, NUL included (longer messages are cut at a UTF-8
/// character boundary).
pub const SIBAP_MESSAGE_LEN: usize = 256;

/// Severity of a validator issue: an error (the file is invalid).
pub const SIBAP_SEVERITY_ERROR: i32 = 0;
/// Severity of a validator issue: a warning (valid, but questionable).
pub const SIBAP_SEVERITY_WARNING: i32 = 1;
/// Severity of a validator issue: information.
pub const SIBAP_SEVERITY_INFO: i32 = 2;

// ---------------------------------------------------------------------------------
// Plain data types

/// What went wrong. Filled by every function that takes a `SibapError *err` (when
/// `err` is not NULL): cleared (status 0, empty strings) on success.
///
/// Ownership: caller-allocated (on the stack is fine); the library only writes it.
#[repr(C)]
pub struct SibapError {
    /// The status the call returned (`SIBAP_OK` or a negative `SIBAP_ERR_*`).
    pub status: i32,
    /// The spec's error-code number (section 9: 1 = BAD_SIGNATURE ... 24 = BAD_STREAM)
    /// when `status` is `SIBAP_ERR_INVALID_FILE`, else 0.
    pub code: u32,
    /// NUL-terminated: the spec's code name (`"BAD_CRC"`) for an invalid file, else the
    /// status name (`"NULL_ARGUMENT"`, `"BUFFER_SIZE"`, ...); empty on success.
    pub code_name: [c_char; SIBAP_CODE_NAME_LEN],
    /// Absolute byte offset in the file of the field at fault (invalid file), else 0.
    pub offset: u64,
    /// NUL-terminated UTF-8 explanation; empty on success.
    pub message: [c_char; SIBAP_MESSAGE_LEN],
}

/// A file's validated `HEAD` (spec 4), as `sibap_read_header` and the decoders give it.
/// Ownership: plain data, caller-allocated.
#[repr(C)]
#[derive(Clone, Copy, Default)]
pub struct SibapHeader {
    /// Format major version (1).
    pub version_major: u8,
    /// Format minor version (0; 1 for files with predictive segments; 2 for a masked initial pose, SIB 1.2; 3 for sorted columns, SIB 1.3). Any value is read.
    pub version_minor: u8,
    /// 0 = generic, 1 = MPEG-4 BAP.
    pub profile: u8,
    /// Index bits `b`.
    pub index_bits: u8,
    /// Frame rate numerator.
    pub frame_rate_num: u32,
    /// Frame rate denominator.
    pub frame_rate_den: u32,
    /// Frames `n`.
    pub frame_count: u32,
    /// Source DOFs `M`: values per decoded frame.
    pub source_dofs: u16,
    /// Coded DOFs `m`.
    pub coded_dofs: u16,
    /// Float-coded columns `F`.
    pub fdf: u16,
    /// Frames per segment `n_d`.
    pub segment_frames: u16,
    /// `frame_count * source_dofs`: the floats a whole decode outputs (the size
    /// `sibap_decode_into` needs).
    pub value_count: u64,
}

impl SibapHeader {
    fn of(h: &FileHeader) -> SibapHeader {
        SibapHeader {
            version_major: sibap::format::VERSION_MAJOR,
            version_minor: h.version_minor,
            profile: h.profile as u8,
            index_bits: h.index_bits,
            frame_rate_num: h.frame_rate.num,
            frame_rate_den: h.frame_rate.den,
            frame_count: h.frame_count,
            source_dofs: h.source_dofs,
            coded_dofs: h.coded_dofs() as u16,
            fdf: h.fdf,
            segment_frames: h.segment_frames,
            value_count: h.frame_count as u64 * h.source_dofs as u64,
        }
    }
}

/// A whole file decoded by `sibap_decode`.
///
/// Ownership: allocated by the library, freed by `sibap_free_decoded` (which frees
/// `frames` too). The caller may read and write the values, never free them itself.
#[repr(C)]
pub struct SibapDecoded {
    /// The file's header.
    pub header: SibapHeader,
    /// `value_count` floats: frame after frame, each `header.source_dofs` values in
    /// source DOF order (bit-exact, spec 7.1).
    pub frames: *mut f32,
    /// Number of floats at `frames` (`header.frame_count * header.source_dofs`).
    pub value_count: usize,
}

/// One validator finding, as `sibap_report_issue` gives it.
///
/// Ownership: the struct is caller-allocated; its `code` and `message` strings are
/// borrowed from the report and valid until `sibap_free_report`.
#[repr(C)]
pub struct SibapIssue {
    /// `SIBAP_SEVERITY_ERROR`, `SIBAP_SEVERITY_WARNING` or `SIBAP_SEVERITY_INFO`.
    pub severity: i32,
    /// NUL-terminated stable code: a spec error-code name for errors, `W_...` / `I_...`
    /// otherwise.
    pub code: *const c_char,
    /// Absolute byte offset of what the issue concerns.
    pub offset: u64,
    /// NUL-terminated UTF-8 explanation.
    pub message: *const c_char,
}

// ---------------------------------------------------------------------------------
// Opaque handles

/// A streaming decoder: feed it bytes in pieces of any size, pull the frames they
/// complete. Opaque; made by `sibap_decoder_new`, freed by `sibap_decoder_free`.
pub struct SibapDecoder {
    inner: StreamDecoder,
    header: Option<SibapHeader>,
    /// Frames decoded but not pulled yet, flat; `queue[start..]` is live.
    queue: Vec<f32>,
    start: usize,
    /// Frame index of each queued frame.
    indices: std::collections::VecDeque<u32>,
    /// Values per frame (`M`), once known.
    dofs: usize,
    /// A panic happened inside this handle: every later call fails.
    poisoned: bool,
    /// Which container the bytes fed so far are (decided by their first 4 bytes).
    container: Container,
}

/// The container of a stream, as far as its first bytes tell (spec 14.1).
enum Container {
    /// Fewer than 4 bytes, all a prefix of the compact magic (and so of SIB's
    /// signature too): held back until the 4th byte decides.
    Undecided(Vec<u8>),
    /// SIB 1.x: every byte goes to the streaming decoder.
    Sib,
    /// A compact file (SIB 1.5): buffered whole (its one CRC is at its end) and
    /// decoded by `sibap_decoder_finish`; then its outcome, repeated by later calls.
    Compact(Vec<u8>, Option<Result<(), SibError>>),
}

/// A validation report. Opaque; made by `sibap_validate`, freed by `sibap_free_report`.
pub struct SibapReport {
    valid: bool,
    errors: usize,
    warnings: usize,
    infos: usize,
    issues: Vec<(i32, CString, u64, CString)>,
}

// ---------------------------------------------------------------------------------
// The boundary

/// Why a call failed, before it is written into a `SibapError`.
enum Failure {
    File(SibError),
    Api(i32, String),
}

fn api<T>(status: i32, message: impl Into<String>) -> Result<T, Failure> {
    Err(Failure::Api(status, message.into()))
}

fn status_name(status: i32) -> &'static str {
    match status {
        SIBAP_OK => "OK",
        SIBAP_PENDING => "PENDING",
        SIBAP_ERR_INVALID_FILE => "INVALID_FILE",
        SIBAP_ERR_NULL_ARGUMENT => "NULL_ARGUMENT",
        SIBAP_ERR_BUFFER_SIZE => "BUFFER_SIZE",
        SIBAP_ERR_STATE => "STATE",
        SIBAP_ERR_PANIC => "PANIC",
        _ => "UNKNOWN_STATUS",
    }
}

/// Copy `s` into a fixed C string buffer, cut at a character boundary, NUL-terminated.
fn fill(dst: &mut [c_char], s: &str) {
    let cap = dst.len() - 1;
    let mut end = s.len().min(cap);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    for (d, &b) in dst.iter_mut().zip(&s.as_bytes()[..end]) {
        *d = if b == 0 { b'?' as c_char } else { b as c_char };
    }
    dst[end] = 0;
}

fn write_error(err: *mut SibapError, status: i32, code: u32, name: &str, offset: u64, message: &str) {
    // SAFETY: the caller passes NULL or a valid, writable SibapError (documented).
    if let Some(e) = unsafe { err.as_mut() } {
        e.status = status;
        e.code = code;
        e.offset = offset;
        fill(&mut e.code_name, name);
        fill(&mut e.message, message);
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        format!("internal panic: {s}")
    } else if let Some(s) = payload.downcast_ref::<String>() {
        format!("internal panic: {s}")
    } else {
        "internal panic".into()
    }
}

/// Run `f` behind the boundary: catch panics, turn failures into a status and fill
/// `err`.
fn guard(err: *mut SibapError, f: impl FnOnce() -> Result<i32, Failure>) -> i32 {
    let outcome = catch_unwind(AssertUnwindSafe(f));
    let (status, code, name, offset, message): (i32, u32, &str, u64, String) = match &outcome {
        Ok(Ok(s)) => (*s, 0, "", 0, String::new()),
        Ok(Err(Failure::File(e))) => (SIBAP_ERR_INVALID_FILE, e.code.number() as u32, e.code.name(), e.offset, e.message.clone()),
        Ok(Err(Failure::Api(s, m))) => (*s, 0, status_name(*s), 0, m.clone()),
        Err(payload) => (SIBAP_ERR_PANIC, 0, status_name(SIBAP_ERR_PANIC), 0, panic_message(payload.as_ref())),
    };
    write_error(err, if status > 0 { SIBAP_OK } else { status }, code, name, offset, &message);
    status
}

/// The caller's bytes. NULL is allowed only with `len == 0`.
///
/// # Safety
/// `data` must point to `len` readable bytes that stay unchanged during the call.
unsafe fn bytes_arg<'a>(data: *const u8, len: usize, what: &str) -> Result<&'a [u8], Failure> {
    if len == 0 {
        return Ok(&[]);
    }
    if data.is_null() {
        return api(SIBAP_ERR_NULL_ARGUMENT, format!("{what} is NULL with a length of {len}"));
    }
    if len > isize::MAX as usize {
        return api(SIBAP_ERR_BUFFER_SIZE, format!("{what}: length {len} is larger than any buffer"));
    }
    // SAFETY: non-null, length bounded, validity promised by the caller.
    Ok(unsafe { std::slice::from_raw_parts(data, len) })
}

/// The caller's float buffer. NULL is allowed only with `len == 0`.
///
/// # Safety
/// `out` must point to `len` writable floats not otherwise accessed during the call.
unsafe fn floats_arg<'a>(out: *mut f32, len: usize, what: &str) -> Result<&'a mut [f32], Failure> {
    if len == 0 {
        return Ok(&mut []);
    }
    if out.is_null() {
        return api(SIBAP_ERR_NULL_ARGUMENT, format!("{what} is NULL with a length of {len}"));
    }
    if len > isize::MAX as usize / 4 {
        return api(SIBAP_ERR_BUFFER_SIZE, format!("{what}: length {len} is larger than any buffer"));
    }
    if !out.is_aligned() {
        return api(SIBAP_ERR_BUFFER_SIZE, format!("{what} is not aligned for float"));
    }
    // SAFETY: non-null, aligned, length bounded, validity promised by the caller.
    Ok(unsafe { std::slice::from_raw_parts_mut(out, len) })
}

fn null_arg<T>(what: &str) -> Result<T, Failure> {
    api(SIBAP_ERR_NULL_ARGUMENT, format!("{what} is NULL"))
}

fn options() -> DecoderOptions {
    DecoderOptions::default()
}

fn static_cstr(cell: &'static OnceLock<CString>, s: &str) -> *const c_char {
    cell.get_or_init(|| CString::new(s.replace('\0', "?")).unwrap_or_default()).as_ptr()
}

// ---------------------------------------------------------------------------------
// Versions and names

/// The version of this library (the sibap format crate's release), e.g. `"0.2.0"`.
///
/// Ownership: a static NUL-terminated string; never free it.
#[no_mangle]
pub extern "C" fn sibap_version() -> *const c_char {
    static V: OnceLock<CString> = OnceLock::new();
    catch_unwind(|| static_cstr(&V, env!("CARGO_PKG_VERSION"))).unwrap_or(c"?".as_ptr())
}

/// The SIB specification version this library implements, e.g. `"SIB 1.1"`.
///
/// Ownership: a static NUL-terminated string; never free it.
#[no_mangle]
pub extern "C" fn sibap_spec_version() -> *const c_char {
    static V: OnceLock<CString> = OnceLock::new();
    catch_unwind(|| static_cstr(&V, sibap::conformance::SPEC_VERSION)).unwrap_or(c"?".as_ptr())
}

/// The name of a status code (`SIBAP_ERR_BUFFER_SIZE` -> `"BUFFER_SIZE"`), or
/// `"UNKNOWN_STATUS"`.
///
/// Ownership: a static NUL-terminated string; never free it.
#[no_mangle]
pub extern "C" fn sibap_status_name(status: i32) -> *const c_char {
    match status {
        SIBAP_OK => c"OK",
        SIBAP_PENDING => c"PENDING",
        SIBAP_ERR_INVALID_FILE => c"INVALID_FILE",
        SIBAP_ERR_NULL_ARGUMENT => c"NULL_ARGUMENT",
        SIBAP_ERR_BUFFER_SIZE => c"BUFFER_SIZE",
        SIBAP_ERR_STATE => c"STATE",
        SIBAP_ERR_PANIC => c"PANIC",
        _ => c"UNKNOWN_STATUS",
    }
    .as_ptr()
}

// ---------------------------------------------------------------------------------
// Whole-buffer decoding

/// Read and validate only the header of a file, e.g. to size the buffer of
/// `sibap_decode_into` (`header->value_count` floats).
///
/// - `data`, `len`: the file's bytes (at least up to the end of `HEAD`); borrowed for
///   the call only. `data` may be NULL only if `len` is 0. A compact file (SIB 1.5,
///   beginning with `8A 53 49 63`, `sibap::compact::read_header`) must be given whole:
///   its one CRC, checked first, is at its end.
/// - `header`: written on success; caller-allocated; must not be NULL.
/// - `err`: may be NULL; written as for every function.
///
/// Returns `SIBAP_OK`, or `SIBAP_ERR_INVALID_FILE` (code and offset in `err`), or an
/// argument error.
///
/// # Safety
/// `data` points to `len` readable bytes; `header` and `err` are NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_read_header(data: *const u8, len: usize, header: *mut SibapHeader, err: *mut SibapError) -> i32 {
    guard(err, || {
        // SAFETY: the caller's promise, as documented.
        let bytes = unsafe { bytes_arg(data, len, "data") }?;
        // SAFETY: NULL or valid, as documented.
        let Some(out) = (unsafe { header.as_mut() }) else { return null_arg("header") };
        let limits = options().limits;
        let h = sibap::read_header_any(bytes, &limits);
        let h = h.map_err(Failure::File)?;
        *out = SibapHeader::of(&h);
        Ok(SIBAP_OK)
    })
}

/// Decode a whole file held in memory.
///
/// - `data`, `len`: the whole file, SIB 1.x or compact (SIB 1.5: a file beginning
///   with `8A 53 49 63` is decoded as compact, spec 14.1); borrowed for the call only.
///   `data` may be NULL only if `len` is 0.
/// - `out`: on success `*out` is set to a new `SibapDecoded` that the caller owns and
///   must free with `sibap_free_decoded`; on failure `*out` is set to NULL. Must not
///   be NULL.
/// - `err`: may be NULL.
///
/// Returns `SIBAP_OK` or `SIBAP_ERR_INVALID_FILE` (spec code, name and offset in
/// `err`), or an argument error. The default limits of spec 8 apply.
///
/// # Safety
/// `data` points to `len` readable bytes; `out` and `err` are NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_decode(data: *const u8, len: usize, out: *mut *mut SibapDecoded, err: *mut SibapError) -> i32 {
    // SAFETY: NULL or valid, as documented.
    if let Some(o) = unsafe { out.as_mut() } {
        *o = std::ptr::null_mut();
    }
    guard(err, || {
        // SAFETY: the caller's promise, as documented.
        let bytes = unsafe { bytes_arg(data, len, "data") }?;
        // SAFETY: NULL or valid, as documented.
        let Some(slot) = (unsafe { out.as_mut() }) else { return null_arg("out") };
        let d = sibap::decode_any(bytes, options());
        let d = d.map_err(Failure::File)?;
        let values: Box<[f32]> = d.frames.into_boxed_slice();
        let value_count = values.len();
        let frames = Box::into_raw(values) as *mut f32;
        *slot = Box::into_raw(Box::new(SibapDecoded { header: SibapHeader::of(&d.header), frames, value_count }));
        Ok(SIBAP_OK)
    })
}

/// Free what `sibap_decode` returned (the struct and its frames). NULL is a no-op.
/// The pointer must not be used afterwards, nor freed twice.
///
/// # Safety
/// `decoded` is NULL or a pointer `sibap_decode` returned and not yet freed.
#[no_mangle]
pub unsafe extern "C" fn sibap_free_decoded(decoded: *mut SibapDecoded) {
    if decoded.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: made by Box::into_raw in sibap_decode, freed once (caller's promise).
        let d = unsafe { Box::from_raw(decoded) };
        // SAFETY: `frames`/`value_count` are the boxed slice sibap_decode leaked.
        drop(unsafe { Box::from_raw(std::ptr::slice_from_raw_parts_mut(d.frames, d.value_count)) });
    }));
}

/// Decode a whole file into a caller's buffer of exactly `header.value_count` floats
/// (size it with `sibap_read_header`), without any per-frame allocation.
///
/// - `data`, `len`: the whole file, SIB 1.x or compact (as `sibap_decode`); borrowed
///   for the call only.
/// - `out`, `out_len`: the caller's buffer and its length in floats; written frame
///   after frame (source DOF order). On failure its content is unspecified. May be NULL
///   only if `out_len` is 0.
/// - `header`: may be NULL; else receives the file's header on success.
/// - `err`: may be NULL.
///
/// Returns `SIBAP_OK`, `SIBAP_ERR_INVALID_FILE`, or `SIBAP_ERR_BUFFER_SIZE` when
/// `out_len` is not the file's `value_count` (the message says the size needed).
///
/// # Safety
/// `data` points to `len` readable bytes, `out` to `out_len` writable floats;
/// `header` and `err` are NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_decode_into(data: *const u8, len: usize, out: *mut f32, out_len: usize, header: *mut SibapHeader, err: *mut SibapError) -> i32 {
    guard(err, || {
        // SAFETY: the caller's promises, as documented.
        let bytes = unsafe { bytes_arg(data, len, "data") }?;
        // SAFETY: as above.
        let buf = unsafe { floats_arg(out, out_len, "out") }?;
        if sibap::compact::is_compact(bytes) {
            let h = compact_decode_into(bytes, buf)?;
            // SAFETY: NULL or valid, as documented.
            if let Some(hd) = unsafe { header.as_mut() } {
                *hd = SibapHeader::of(&h);
            }
            return Ok(SIBAP_OK);
        }
        let h = match sibap::decode_into(bytes, buf, options()) {
            Ok(d) => d.header,
            Err(sibap::DecodeIntoError::File(e)) => return Err(Failure::File(e)),
            Err(sibap::DecodeIntoError::OutputSize { needed, got }) => {
                return api(SIBAP_ERR_BUFFER_SIZE, format!("the output buffer holds {got} floats; the file decodes to {needed}"))
            }
            #[allow(unreachable_patterns)]
            Err(e) => return api(SIBAP_ERR_STATE, e.to_string()),
        };
        // SAFETY: NULL or valid, as documented.
        if let Some(hd) = unsafe { header.as_mut() } {
            *hd = SibapHeader::of(&h);
        }
        Ok(SIBAP_OK)
    })
}

/// `sibap_decode_into` of a compact file, in the steps of SIB 1.x's: the header, the
/// buffer's size against it, then the frames pushed into `buf`.
fn compact_decode_into(bytes: &[u8], buf: &mut [f32]) -> Result<FileHeader, Failure> {
    let h = sibap::compact::read_header(bytes, &options().limits).map_err(Failure::File)?;
    let (needed, m) = (h.frame_count as u64 * h.source_dofs as u64, h.source_dofs as usize);
    if needed != buf.len() as u64 {
        return api(SIBAP_ERR_BUFFER_SIZE, format!("the output buffer holds {} floats; the file decodes to {needed}", buf.len()));
    }
    sibap::compact::decode_events(bytes, options(), &mut |e| {
        if let Event::Frame { index, values } = e {
            let at = index as usize * m;
            if let Some(row) = buf.get_mut(at..at + values.len()) {
                row.copy_from_slice(values);
            }
        }
    })
    .map_err(Failure::File)?;
    Ok(h)
}

// ---------------------------------------------------------------------------------
// Streaming decoding

/// Make a streaming decoder (default limits, strict mode).
///
/// Ownership: the caller owns the handle and must free it with `sibap_decoder_free`.
/// Returns NULL only if the library failed internally.
#[no_mangle]
pub extern "C" fn sibap_decoder_new() -> *mut SibapDecoder {
    catch_unwind(|| {
        Box::into_raw(Box::new(SibapDecoder {
            inner: StreamDecoder::new(options()),
            header: None,
            queue: Vec::new(),
            start: 0,
            indices: Default::default(),
            dofs: 0,
            poisoned: false,
            container: Container::Undecided(Vec::new()),
        }))
    })
    .unwrap_or(std::ptr::null_mut())
}

/// Run `f` on a decoder handle behind the boundary; a panic poisons the handle.
fn with_decoder(dec: *mut SibapDecoder, err: *mut SibapError, f: impl FnOnce(&mut SibapDecoder) -> Result<i32, Failure>) -> i32 {
    guard(err, || {
        // SAFETY: NULL or a live handle from sibap_decoder_new (documented).
        let Some(d) = (unsafe { dec.as_mut() }) else { return null_arg("decoder") };
        if d.poisoned {
            return api(SIBAP_ERR_STATE, "the decoder is unusable after an internal panic");
        }
        match catch_unwind(AssertUnwindSafe(|| f(d))) {
            Ok(r) => r,
            Err(p) => {
                d.poisoned = true;
                std::panic::resume_unwind(p)
            }
        }
    })
}

/// Offer the next `len` bytes of the file. Every frame they complete is queued for
/// `sibap_decoder_next_frame`; the decoder itself holds at most one chunk plus the
/// pose, so pull the queued frames after each feed to keep memory flat. A compact
/// file (SIB 1.5, beginning with `8A 53 49 63`) cannot be decoded before its end (its
/// one CRC is there): its bytes are kept, and `sibap_decoder_finish` decodes it and
/// queues its header and frames.
///
/// - `dec`: a handle from `sibap_decoder_new`; must not be NULL.
/// - `data`, `len`: borrowed for the call only (the decoder copies what it keeps).
///   `data` may be NULL only if `len` is 0.
/// - `err`: may be NULL.
///
/// Returns `SIBAP_OK`, or `SIBAP_ERR_INVALID_FILE` at the first fault (the frames
/// before it stay queued and can still be pulled; every later feed or finish returns
/// the same error).
///
/// # Safety
/// `dec` is NULL or a live handle; `data` points to `len` readable bytes; `err` is
/// NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_decoder_feed(dec: *mut SibapDecoder, data: *const u8, len: usize, err: *mut SibapError) -> i32 {
    with_decoder(dec, err, |d| {
        // SAFETY: the caller's promise, as documented.
        let bytes = unsafe { bytes_arg(data, len, "data") }?;
        if d.start > 0 && d.start * 2 >= d.queue.len() {
            d.queue.drain(..d.start);
            d.start = 0;
        }
        let held = match &mut d.container {
            Container::Sib => None,
            Container::Compact(kept, None) => {
                kept.extend_from_slice(bytes);
                return Ok(SIBAP_OK);
            }
            Container::Compact(_, Some(Err(e))) => return Err(Failure::File(e.clone())),
            Container::Compact(_, Some(Ok(()))) => return api(SIBAP_ERR_STATE, "the compact file was finished: no byte may follow"),
            Container::Undecided(prefix) => {
                prefix.extend_from_slice(bytes);
                let n = prefix.len().min(sibap::compact::MAGIC.len());
                if prefix[..n] != sibap::compact::MAGIC[..n] {
                    Some(std::mem::take(prefix))
                } else if n == sibap::compact::MAGIC.len() {
                    d.container = Container::Compact(std::mem::take(prefix), None);
                    return Ok(SIBAP_OK);
                } else {
                    return Ok(SIBAP_OK);
                }
            }
        };
        if let Some(prefix) = held {
            d.container = Container::Sib;
            return feed_sib(d, &prefix);
        }
        feed_sib(d, bytes)
    })
}

/// Queue the header and frames of a decoder's events.
fn queue_event(header: &mut Option<SibapHeader>, dofs: &mut usize, queue: &mut Vec<f32>, indices: &mut std::collections::VecDeque<u32>, ev: Event<'_>) {
    match ev {
        Event::Header(h) => {
            *header = Some(SibapHeader::of(h));
            *dofs = h.source_dofs as usize;
        }
        Event::Frame { index, values } => {
            queue.extend_from_slice(values);
            indices.push_back(index);
        }
        _ => {}
    }
}

/// SIB 1.x bytes to the streaming decoder.
fn feed_sib(d: &mut SibapDecoder, bytes: &[u8]) -> Result<i32, Failure> {
    let SibapDecoder { inner, header, queue, indices, dofs, .. } = d;
    inner.feed(bytes, &mut |ev| queue_event(header, dofs, queue, indices, ev)).map_err(Failure::File)?;
    Ok(SIBAP_OK)
}

/// Copy the header into `*header` once `HEAD` has been read.
///
/// Returns `SIBAP_OK`, `SIBAP_PENDING` (not read yet), or an argument error.
///
/// # Safety
/// `dec` is NULL or a live handle; `header` and `err` are NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_decoder_header(dec: *mut SibapDecoder, header: *mut SibapHeader, err: *mut SibapError) -> i32 {
    with_decoder(dec, err, |d| {
        // SAFETY: NULL or valid, as documented.
        let Some(out) = (unsafe { header.as_mut() }) else { return null_arg("header") };
        match d.header {
            Some(h) => {
                *out = h;
                Ok(SIBAP_OK)
            }
            None => Ok(SIBAP_PENDING),
        }
    })
}

/// The number of decoded frames queued and not yet pulled (0 for a NULL handle).
///
/// # Safety
/// `dec` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn sibap_decoder_frames_ready(dec: *const SibapDecoder) -> usize {
    catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: NULL or a live handle (documented).
        unsafe { dec.as_ref() }.map_or(0, |d| d.indices.len())
    }))
    .unwrap_or(0)
}

/// Pull the oldest queued frame into the caller's memory.
///
/// - `out`, `out_len`: at least `header.source_dofs` floats; the frame's values are
///   written to `out[0 .. source_dofs]` (source DOF order). Caller-owned.
/// - `index`: may be NULL; else receives the frame's index (0-based).
/// - `err`: may be NULL.
///
/// Returns `SIBAP_OK` (a frame was written), `SIBAP_PENDING` (no frame queued: feed
/// more, or the file is complete), `SIBAP_ERR_BUFFER_SIZE` (`out_len` too small; the
/// frame stays queued), or an argument error.
///
/// # Safety
/// `dec` is NULL or a live handle; `out` points to `out_len` writable floats;
/// `index` and `err` are NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_decoder_next_frame(dec: *mut SibapDecoder, out: *mut f32, out_len: usize, index: *mut u32, err: *mut SibapError) -> i32 {
    with_decoder(dec, err, |d| {
        let Some(&i) = d.indices.front() else { return Ok(SIBAP_PENDING) };
        let m = d.dofs;
        if out_len < m {
            return api(SIBAP_ERR_BUFFER_SIZE, format!("the output buffer holds {out_len} floats; a frame has {m}"));
        }
        // SAFETY: the caller's promise, as documented.
        let buf = unsafe { floats_arg(out, out_len, "out") }?;
        buf[..m].copy_from_slice(&d.queue[d.start..d.start + m]);
        d.start += m;
        d.indices.pop_front();
        if d.indices.is_empty() {
            d.queue.clear();
            d.start = 0;
        }
        // SAFETY: NULL or valid, as documented.
        if let Some(ix) = unsafe { index.as_mut() } {
            *ix = i;
        }
        Ok(SIBAP_OK)
    })
}

/// Signal the end of the input. Returns `SIBAP_OK` if the file was complete and valid
/// (`DONE` was read), else `SIBAP_ERR_INVALID_FILE` (`TRUNCATED`, or the earlier
/// error). Queued frames can still be pulled after it. A compact file is decoded
/// here: its header and its frames (those before a fault, if any) are queued.
///
/// # Safety
/// `dec` is NULL or a live handle; `err` is NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_decoder_finish(dec: *mut SibapDecoder, err: *mut SibapError) -> i32 {
    with_decoder(dec, err, |d| {
        match &mut d.container {
            Container::Sib => {}
            // Fewer than 4 bytes: the streaming decoder says TRUNCATED at their length,
            // as the compact reader would.
            Container::Undecided(prefix) => {
                let prefix = std::mem::take(prefix);
                d.container = Container::Sib;
                feed_sib(d, &prefix)?;
            }
            Container::Compact(kept, outcome) => {
                if outcome.is_none() {
                    let SibapDecoder { header, queue, indices, dofs, .. } = d;
                    let r = sibap::compact::decode_events(kept, options(), &mut |ev| queue_event(header, dofs, queue, indices, ev));
                    *kept = Vec::new();
                    *outcome = Some(r);
                }
                return outcome.clone().expect("decoded above").map(|()| SIBAP_OK).map_err(Failure::File);
            }
        }
        d.inner.finish().map_err(Failure::File)?;
        Ok(SIBAP_OK)
    })
}

/// Free a decoder handle and any frames still queued. NULL is a no-op. The handle must
/// not be used afterwards, nor freed twice.
///
/// # Safety
/// `dec` is NULL or a live handle from `sibap_decoder_new`.
#[no_mangle]
pub unsafe extern "C" fn sibap_decoder_free(dec: *mut SibapDecoder) {
    if dec.is_null() {
        return;
    }
    // SAFETY: made by Box::into_raw in sibap_decoder_new, freed once (caller's promise).
    let _ = catch_unwind(AssertUnwindSafe(|| drop(unsafe { Box::from_raw(dec) })));
}

// ---------------------------------------------------------------------------------
// Validation

/// Validate a file and make a report of every error, warning and info (each with its
/// stable code, byte offset and message). A compact file (SIB 1.5) is validated
/// through its expansion, the offsets mapped back to its own bytes. An invalid file
/// is not a failure of this call: it returns `SIBAP_OK` with a report whose
/// `sibap_report_valid` is 0.
///
/// - `data`, `len`: the whole file; borrowed for the call only.
/// - `out`: on success `*out` is set to a new report that the caller owns and must
///   free with `sibap_free_report`; NULL on failure. Must not be NULL.
/// - `err`: may be NULL.
///
/// # Safety
/// `data` points to `len` readable bytes; `out` and `err` are NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_validate(data: *const u8, len: usize, out: *mut *mut SibapReport, err: *mut SibapError) -> i32 {
    // SAFETY: NULL or valid, as documented.
    if let Some(o) = unsafe { out.as_mut() } {
        *o = std::ptr::null_mut();
    }
    guard(err, || {
        // SAFETY: the caller's promise, as documented.
        let bytes = unsafe { bytes_arg(data, len, "data") }?;
        // SAFETY: NULL or valid, as documented.
        let Some(slot) = (unsafe { out.as_mut() }) else { return null_arg("out") };
        let r = sibap::validator::validate(bytes);
        let cstr = |s: &str| CString::new(s.replace('\0', "?")).unwrap_or_default();
        let issues = r
            .issues
            .iter()
            .map(|i| {
                #[allow(unreachable_patterns)]
                let severity = match i.severity {
                    sibap::validator::Severity::Error => SIBAP_SEVERITY_ERROR,
                    sibap::validator::Severity::Warning => SIBAP_SEVERITY_WARNING,
                    _ => SIBAP_SEVERITY_INFO,
                };
                (severity, cstr(&i.code), i.offset, cstr(&i.message))
            })
            .collect();
        let report = SibapReport { valid: r.valid, errors: r.errors, warnings: r.warnings, infos: r.infos, issues };
        *slot = Box::into_raw(Box::new(report));
        Ok(SIBAP_OK)
    })
}

/// 1 if the report's file is valid, 0 if not, `SIBAP_ERR_NULL_ARGUMENT` for NULL.
///
/// # Safety
/// `report` is NULL or a live report.
#[no_mangle]
pub unsafe extern "C" fn sibap_report_valid(report: *const SibapReport) -> i32 {
    // SAFETY: NULL or a live report (documented).
    match unsafe { report.as_ref() } {
        Some(r) => r.valid as i32,
        None => SIBAP_ERR_NULL_ARGUMENT,
    }
}

/// The number of issues in the report (0 for NULL). Issues are numbered
/// `0 .. count - 1` for `sibap_report_issue`.
///
/// # Safety
/// `report` is NULL or a live report.
#[no_mangle]
pub unsafe extern "C" fn sibap_report_issue_count(report: *const SibapReport) -> usize {
    // SAFETY: NULL or a live report (documented).
    unsafe { report.as_ref() }.map_or(0, |r| r.issues.len())
}

/// The numbers of errors, warnings and infos in the report; each out-param may be
/// NULL. Returns `SIBAP_OK` or `SIBAP_ERR_NULL_ARGUMENT` (NULL report).
///
/// # Safety
/// `report` is NULL or a live report; the out-params are NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_report_counts(report: *const SibapReport, errors: *mut usize, warnings: *mut usize, infos: *mut usize) -> i32 {
    // SAFETY: NULL or a live report (documented).
    let Some(r) = (unsafe { report.as_ref() }) else { return SIBAP_ERR_NULL_ARGUMENT };
    for (p, v) in [(errors, r.errors), (warnings, r.warnings), (infos, r.infos)] {
        // SAFETY: NULL or valid (documented).
        if let Some(p) = unsafe { p.as_mut() } {
            *p = v;
        }
    }
    SIBAP_OK
}

/// Issue `i` of the report into `*issue` (its strings are borrowed from the report,
/// valid until `sibap_free_report`).
///
/// Returns `SIBAP_OK`, `SIBAP_ERR_BUFFER_SIZE` (`i` out of range) or
/// `SIBAP_ERR_NULL_ARGUMENT`.
///
/// # Safety
/// `report` is NULL or a live report; `issue` and `err` are NULL or valid.
#[no_mangle]
pub unsafe extern "C" fn sibap_report_issue(report: *const SibapReport, i: usize, issue: *mut SibapIssue, err: *mut SibapError) -> i32 {
    guard(err, || {
        // SAFETY: NULL or a live report (documented).
        let Some(r) = (unsafe { report.as_ref() }) else { return null_arg("report") };
        // SAFETY: NULL or valid (documented).
        let Some(out) = (unsafe { issue.as_mut() }) else { return null_arg("issue") };
        let Some((severity, code, offset, message)) = r.issues.get(i) else {
            return api(SIBAP_ERR_BUFFER_SIZE, format!("issue {i} out of range: the report has {}", r.issues.len()));
        };
        *out = SibapIssue { severity: *severity, code: code.as_ptr(), offset: *offset, message: message.as_ptr() };
        Ok(SIBAP_OK)
    })
}

/// Free a report from `sibap_validate` (and the strings its issues borrowed). NULL is
/// a no-op. It must not be used afterwards, nor freed twice.
///
/// # Safety
/// `report` is NULL or a live report.
#[no_mangle]
pub unsafe extern "C" fn sibap_free_report(report: *mut SibapReport) {
    if report.is_null() {
        return;
    }
    // SAFETY: made by Box::into_raw in sibap_validate, freed once (caller's promise).
    let _ = catch_unwind(AssertUnwindSafe(|| drop(unsafe { Box::from_raw(report) })));
}

/// The spec name of an error-code number (`4` -> `"BAD_CRC"`), or NULL for a number
/// that is no code.
///
/// Ownership: a static NUL-terminated string; never free it.
#[no_mangle]
pub extern "C" fn sibap_error_code_name(code: u32) -> *const c_char {
    static NAMES: OnceLock<Vec<(u32, CString)>> = OnceLock::new();
    catch_unwind(|| {
        let names = NAMES.get_or_init(|| sibap::ErrorCode::ALL.iter().map(|c| (c.number() as u32, CString::new(c.name()).unwrap_or_default())).collect());
        names.iter().find(|(n, _)| *n == code).map_or(std::ptr::null(), |(_, s)| s.as_ptr())
    })
    .unwrap_or(std::ptr::null())
}

/// The boundary every entry point runs behind, for tests: `f` may panic; the panic is
/// caught and reported as `SIBAP_ERR_PANIC` in `err`.
#[doc(hidden)]
pub fn guard_for_tests(err: *mut SibapError, f: impl FnOnce() -> i32) -> i32 {
    guard(err, || Ok(f()))
}

/// The code name an error struct holds, as a Rust string (for tests and Rust callers).
pub fn error_code_name(e: &SibapError) -> &str {
    // SAFETY: `fill` always NUL-terminates within the array.
    unsafe { CStr::from_ptr(e.code_name.as_ptr()) }.to_str().unwrap_or("")
}

/// The message an error struct holds, as a Rust string.
pub fn error_message(e: &SibapError) -> &str {
    // SAFETY: `fill` always NUL-terminates within the array.
    unsafe { CStr::from_ptr(e.message.as_ptr()) }.to_str().unwrap_or("")
}

impl SibapError {
    /// An empty error, ready to pass as an out-param.
    pub fn new() -> SibapError {
        SibapError { status: 0, code: 0, code_name: [0; SIBAP_CODE_NAME_LEN], offset: 0, message: [0; SIBAP_MESSAGE_LEN] }
    }
}

impl Default for SibapError {
    fn default() -> Self {
        SibapError::new()
    }
}
