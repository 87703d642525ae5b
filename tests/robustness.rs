//! Robustness of every reader against damaged and hostile input.
//!
//! 1. Exhaustive damage of the golden files (the synthesized files of
//!    `sibap_fuzzing::golden_files` and, when generated, the valid conformance
//!    vectors `conformance/vectors/v-*.sib`): truncation at every byte offset and
//!    every single-bit flip, through every entry point (whole-buffer decoder, binrw
//!    model, streaming in pieces, `decode_into`, recovery mode). With the CRCs as
//!    written every flip must be rejected with the error the spec's order of checks
//!    predicts; with the CRCs deliberately recomputed a flip may only be accepted
//!    when the result is another valid file, and never in the signature or in the
//!    framing (length, type) of a critical chunk.
//! 2. Resource bounds: small hostile inputs (huge declared counts, tables, frame
//!    totals, chunk lengths) cannot make a reader allocate beyond its limits. This
//!    binary's global allocator counts bytes per thread, so each measurement sees
//!    only its own test's allocations.
//! 3. Linear work: decoding `k`, `2k`, `4k`, ... copies of a crafted pattern costs a
//!    deterministic amount of work (allocator calls, bytes allocated, events) that
//!    grows linearly with the input; no wall clock is used.
//! 4. The same bounds for the motion text readers (declared frame counts are never
//!    used to allocate; reading is linear) and the baseline codec's reader.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use sibap::decoder::list_chunks;
use sibap::format::{CodingMode, SIGNATURE};
use sibap::{decode, decode_into, read_header, DecoderOptions, ErrorCode, Event, Limits, Recovery, SibFile, StreamDecoder};
use sibap_fuzzing::{chunk, fix_crcs, golden_files, via_decoder, via_model, via_stream, Outcome};

// ---------------------------------------------------------------------------------
// A counting allocator: per-thread current, peak and total bytes, and call count.

struct Counting;

thread_local! {
    static CURRENT: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
    static CALLS: Cell<u64> = const { Cell::new(0) };
    static TOTAL: Cell<u64> = const { Cell::new(0) };
}

fn note_alloc(size: usize) {
    let _ = CURRENT.try_with(|c| {
        let now = c.get() + size as isize;
        c.set(now);
        let _ = PEAK.try_with(|p| p.set(p.get().max(now)));
    });
    let _ = CALLS.try_with(|c| c.set(c.get() + 1));
    let _ = TOTAL.try_with(|t| t.set(t.get() + size as u64));
}

fn note_free(size: usize) {
    let _ = CURRENT.try_with(|c| c.set(c.get() - size as isize));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            note_alloc(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            note_alloc(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        note_free(layout.size());
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            note_free(layout.size());
            note_alloc(new_size);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// What one measured call cost this thread.
#[derive(Clone, Copy, Debug, Default)]
struct Cost {
    /// Highest live heap bytes above the level at the start.
    peak: u64,
    /// Allocation calls (alloc, alloc_zeroed, realloc).
    calls: u64,
    /// Bytes requested in total.
    total: u64,
}

fn measure<R>(f: impl FnOnce() -> R) -> (R, Cost) {
    let base = CURRENT.with(|c| c.get());
    PEAK.with(|p| p.set(base));
    let calls0 = CALLS.with(|c| c.get());
    let total0 = TOTAL.with(|t| t.get());
    let r = f();
    let cost = Cost { peak: (PEAK.with(|p| p.get()) - base).max(0) as u64, calls: CALLS.with(|c| c.get()) - calls0, total: TOTAL.with(|t| t.get()) - total0 };
    (r, cost)
}

// ---------------------------------------------------------------------------------
// Golden files.

fn golden() -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = golden_files().into_iter().enumerate().map(|(i, b)| (format!("synth-{i:02}"), b)).collect();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("conformance/vectors");
    let mut vectors: Vec<_> = std::fs::read_dir(&dir).map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_else(|_| Vec::new());
    vectors.retain(|p: &std::path::PathBuf| {
        let name = p.file_name().unwrap().to_string_lossy();
        name.starts_with("v-") && name.ends_with(".sib")
    });
    vectors.sort();
    if vectors.is_empty() {
        eprintln!("NOTE: no conformance vectors v-*.sib in {}; golden files are the synthesized ones only", dir.display());
    }
    for p in vectors {
        let bytes = std::fs::read(&p).unwrap();
        // A compact file (spec 14) has no chunks, whose damage these tests predict: its
        // own damage is tests/compact.rs's.
        if sibap::compact::is_compact(&bytes) {
            continue;
        }
        // Exhaustive flips cost O(bits); keep to vectors of a reasonable size.
        if bytes.len() > 64 << 10 {
            eprintln!("NOTE: {} is over 64 KiB; exhaustive damage skipped for it", p.display());
            continue;
        }
        assert!(decode(&bytes, DecoderOptions::default()).is_ok(), "{}: a valid vector (v-*) is rejected", p.display());
        v.push((p.file_name().unwrap().to_string_lossy().to_string(), bytes));
    }
    v
}

fn strict() -> DecoderOptions {
    DecoderOptions::default().with_limits(Limits::default()).with_recovery(Recovery::Strict)
}

fn lenient() -> DecoderOptions {
    DecoderOptions::default().with_limits(Limits::default()).with_recovery(Recovery::ResumeAtAnchor)
}

fn via_decode_into(bytes: &[u8]) -> Result<(), (ErrorCode, u64)> {
    let values = match read_header(bytes, &Limits::default()) {
        Ok(h) => h.frame_count as usize * h.source_dofs as usize,
        Err(_) => 0,
    };
    let mut out = vec![0f32; values];
    match decode_into(bytes, &mut out, strict()) {
        Ok(_) => Ok(()),
        Err(sibap::DecodeIntoError::File(e)) => Err((e.code, e.offset)),
        Err(e) => panic!("decode_into: {e}"),
    }
}

/// All readers on one input; they must agree. Returns the common outcome. The
/// streaming decoder is fed byte by byte and in mixed pieces when `bytewise`,
/// else in mixed pieces only (the flip tests run this half a million times).
fn all_readers(bytes: &[u8], what: &str, bytewise: bool) -> Outcome {
    let a = via_decoder(bytes, Limits::default());
    let b = via_model(bytes, Limits::default());
    assert_eq!(a, b, "{what}: decoder and model disagree");
    let patterns: &[&[usize]] = if bytewise { &[&[1], &[7, 1, 300]] } else { &[&[7, 1, 300]] };
    for pieces in patterns {
        assert_eq!(via_stream(bytes, pieces, Limits::default()), a, "{what}: streaming in pieces {pieces:?} differs");
    }
    assert_eq!(via_decode_into(bytes), a.as_ref().map(|_| ()).map_err(|e| *e), "{what}: decode_into differs");
    a
}

#[test]
fn truncation_at_every_offset_is_truncated_for_every_reader() {
    for (name, bytes) in golden() {
        for cut in 0..bytes.len() {
            let what = format!("{name} cut at {cut}");
            let r = all_readers(&bytes[..cut], &what, true);
            assert_eq!(r, Err((ErrorCode::Truncated, cut as u64)), "{what}");
            // Recovery mode never recovers from missing bytes (framing is fatal).
            let l = decode(&bytes[..cut], lenient()).map(|_| ()).map_err(|e| (e.code, e.offset));
            assert_eq!(l, Err((ErrorCode::Truncated, cut as u64)), "{what}, recovery mode");
        }
    }
}

/// The chunks of a valid file: (type, offset of the length field, payload length).
fn chunks_of(bytes: &[u8]) -> Vec<([u8; 4], usize, usize)> {
    let (list, err) = list_chunks(bytes, &Limits::default());
    assert!(err.is_none());
    list.iter().map(|c| (c.chunk_type.as_bytes().try_into().unwrap(), c.offset as usize, c.length as usize)).collect()
}

/// The error the spec's order of checks (3.3) predicts for a flip of bit `bit` of
/// byte `i` of a valid file with its CRCs as written: `None` when only "some error"
/// can be said (a flipped chunk length reframes the rest of the file).
fn predicted(bytes: &[u8], chunks: &[([u8; 4], usize, usize)], i: usize, bit: u8) -> Option<(ErrorCode, u64)> {
    if i < 8 {
        return Some((ErrorCode::BadSignature, 0));
    }
    let &(_, at, len) = chunks.iter().find(|c| (c.1..c.1 + 12 + c.2).contains(&i)).expect("every byte is in a chunk");
    let crc_at = (at + 8 + len) as u64;
    match i - at {
        0..=3 => None,
        4..=7 => {
            let b = bytes[i] ^ (1 << bit);
            if b.is_ascii_alphabetic() {
                Some((ErrorCode::BadCrc, crc_at))
            } else {
                Some((ErrorCode::BadChunkType, at as u64 + 4))
            }
        }
        _ => Some((ErrorCode::BadCrc, crc_at)),
    }
}

#[test]
fn every_single_bit_flip_is_rejected_with_the_predicted_error() {
    let mut total = 0usize;
    for (name, bytes) in golden() {
        let chunks = chunks_of(&bytes);
        let clean = decode(&bytes, strict()).unwrap().frames;
        let model = SibFile::read(&bytes, &Limits::default()).unwrap();
        for i in 0..bytes.len() {
            for bit in 0..8u8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                let what = format!("{name} byte {i} bit {bit}");
                let r = all_readers(&b, &what, false);
                let e = r.expect_err(&format!("{what}: a flipped file was accepted"));
                if let Some(want) = predicted(&bytes, &chunks, i, bit) {
                    assert_eq!(e, want, "{what}");
                }
                total += 1;
                // Recovery mode: a damaged SEGM (intact framing) loses frames but the
                // decode succeeds, keeps n rows, and every frame before the damaged
                // segment and from the next anchored segment on is exact.
                let segm = chunks.iter().enumerate().find(|(_, c)| &c.0 == b"SEGM" && (c.1 + 8..c.1 + 12 + c.2).contains(&i));
                let Some((k, _)) = segm else { continue };
                let l = decode(&b, lenient()).unwrap_or_else(|e| panic!("{what}: recovery fails: {e}"));
                assert_eq!(l.frames.len(), clean.len(), "{what}: recovery must keep n rows");
                let s = k - chunks.iter().take(k).filter(|c| &c.0 != b"SEGM").count();
                let m = model.header.source_dofs as usize;
                let lost_from = model.segments[s].first_frame as usize;
                let resume = model.segments[s + 1..].iter().find(|g| g.anchor.is_some()).map_or(model.header.frame_count as usize, |g| g.first_frame as usize);
                let exact = |r: std::ops::Range<usize>| r.start * m..r.end * m;
                assert!(
                    l.frames[exact(0..lost_from)].iter().zip(&clean[exact(0..lost_from)]).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{what}: recovery changed frames before the damage"
                );
                let n = model.header.frame_count as usize;
                let last_good = &clean[exact(lost_from - 1..lost_from)];
                for f in lost_from..resume {
                    assert!(
                        l.frames[exact(f..f + 1)].iter().zip(last_good).all(|(a, b)| a.to_bits() == b.to_bits()),
                        "{what}: lost frame {f} does not repeat the last good pose"
                    );
                }
                assert!(
                    l.frames[exact(resume..n)].iter().zip(&clean[exact(resume..n)]).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{what}: recovery differs after the anchor"
                );
            }
        }
    }
    eprintln!("{total} bit flips rejected");
}

#[test]
fn bit_flips_with_recomputed_crcs_are_rejected_or_form_another_valid_file() {
    // A flip behind a recomputed CRC is a deliberate edit; the readers must still
    // agree, never accept a damaged framing, and accept only files that are valid
    // in full (the canonical rewrite reads back to the same model and frames).
    let (mut accepted, mut rejected) = (0usize, 0usize);
    let mut accepted_where = std::collections::BTreeMap::<String, usize>::new();
    // Files up to 2 KB (most of the set): each accepted flip costs a full decode,
    // model read and rewrite, and the large vectors add little but minutes.
    for (name, bytes) in golden().into_iter().filter(|(_, b)| b.len() <= 2048) {
        let chunks = chunks_of(&bytes);
        let mut full_check_done = None;
        for i in 0..bytes.len() {
            for bit in 0..8u8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                fix_crcs(&mut b);
                if b == bytes {
                    continue; // the flip was in a CRC, which the repair restored
                }
                let what = format!("{name} byte {i} bit {bit} (CRCs recomputed)");
                let r = via_decoder(&b, Limits::default());
                assert_eq!(r, via_model(&b, Limits::default()), "{what}: decoder and model disagree");
                if r.is_err() {
                    rejected += 1;
                    continue;
                }
                // Accepted: for the first accepted bit of each byte, the full
                // differential check (header, skeleton, frames, canonical rewrite)
                // and the streaming decoder (for all eight it takes minutes).
                if full_check_done != Some(i) {
                    full_check_done = Some(i);
                    sibap_fuzzing::differential(&b);
                    assert_eq!(via_stream(&b, &[7, 1, 300], Limits::default()), r, "{what}: streaming differs");
                }
                accepted += 1;
                assert!(i >= 8, "{what}: signature damage accepted");
                let &(ty, at, _) = chunks.iter().find(|c| (c.1..c.1 + 12 + c.2).contains(&i)).unwrap();
                let field = i - at;
                // A critical chunk's framing never survives a change. An ancillary
                // chunk's length may grow over the ancillary chunks after it and, with
                // the CRC recomputed, form another skipped chunk: harmless.
                if field < 4 {
                    assert!(ty[0].is_ascii_lowercase(), "{what}: a changed critical chunk length was accepted");
                } else if field < 8 {
                    // An ancillary chunk that stays ancillary (first letter lowercase) is
                    // skipped whatever its name: harmless (spec 3.2, R-ORDER-4).
                    assert!(ty[0].is_ascii_lowercase() && b[at + 4].is_ascii_lowercase(), "{what}: a changed critical chunk type was accepted");
                }
                let region = if field < 4 {
                    "ancillary length".to_string()
                } else if field < 8 {
                    "ancillary type".to_string()
                } else {
                    format!("{} payload", String::from_utf8_lossy(&ty))
                };
                *accepted_where.entry(region).or_default() += 1;
            }
        }
    }
    eprintln!("recomputed-CRC flips: {rejected} rejected, {accepted} accepted as other valid files: {accepted_where:?}");
    assert!(rejected > 0 && accepted > 0);
}

#[test]
fn strict_and_recovery_agree_on_every_golden_file() {
    let mut modes = std::collections::HashSet::new();
    for (name, bytes) in golden() {
        let s = decode(&bytes, strict()).unwrap();
        let l = decode(&bytes, lenient()).unwrap();
        assert_eq!(s, l, "{name}");
        let model = SibFile::read(&bytes, &Limits::default()).unwrap();
        if name.starts_with("synth-") {
            assert_eq!(model.to_bytes_unchecked(), bytes, "{name}: synthesized files are canonical");
        }
        modes.extend(model.segments.iter().map(|s| s.mode()));
    }
    // Every coding mode of SIB 1.1 occurs across the golden set.
    for mode in [CodingMode::Dense, CodingMode::Sparse, CodingMode::Predictive] {
        assert!(modes.contains(&mode), "no golden file has a {mode:?} segment");
    }
}

// ---------------------------------------------------------------------------------
// Resource bounds.

/// A HEAD chunk (framed) with the given fields; `coded` source DOFs 0..coded are
/// coded, in order.
#[allow(clippy::too_many_arguments)]
fn head(bits: u8, n: u32, src: u16, coded: u16, fdf: u16, nd: u16) -> Vec<u8> {
    let mut p = vec![1u8, 0, 0, bits];
    p.extend_from_slice(&30u32.to_le_bytes());
    p.extend_from_slice(&1u32.to_le_bytes());
    p.extend_from_slice(&n.to_le_bytes());
    for v in [src, coded, fdf, nd] {
        p.extend_from_slice(&v.to_le_bytes());
    }
    let mut mask = vec![0u8; (src as usize).div_ceil(8)];
    for k in 0..coded as usize {
        mask[k / 8] |= 1 << (k % 8);
    }
    p.extend_from_slice(&mask);
    for k in 0..coded {
        p.extend_from_slice(&k.to_le_bytes());
    }
    for _ in 0..src {
        p.extend_from_slice(&0.5f32.to_le_bytes());
    }
    chunk(b"HEAD", &p)
}

/// A SEGM chunk: fixed fields, then `rest` (anchor, table, rows) as given.
fn segm(first: u32, rows: u16, mode: u8, flags: u8, table_len: u32, rest: &[u8]) -> Vec<u8> {
    let mut p = first.to_le_bytes().to_vec();
    p.extend_from_slice(&rows.to_le_bytes());
    p.extend_from_slice(&[mode, flags]);
    p.extend_from_slice(&table_len.to_le_bytes());
    p.extend_from_slice(rest);
    chunk(b"SEGM", &p)
}

fn file(parts: &[&[u8]]) -> Vec<u8> {
    let mut v = SIGNATURE.to_vec();
    for p in parts {
        v.extend_from_slice(p);
    }
    v
}

fn done() -> Vec<u8> {
    chunk(b"DONE", &[])
}

/// Peaks of the readers on one input.
struct Peaks {
    /// The strict decoder's outcome.
    result: Result<(), ErrorCode>,
    /// Largest peak of the strict whole-buffer readers (`decode`, `SibFile::read`).
    whole: u64,
    /// Peak of the streaming decoder (1-byte and 4 KiB pieces), frames dropped.
    stream: u64,
    /// Peak of `decode` in recovery mode, which materializes lost frames.
    recovery: u64,
}

/// Every reader on `bytes`, measured.
fn peak_of_all_readers(bytes: &[u8], limits: Limits) -> Peaks {
    let opts = DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict);
    let (r, c1) = measure(|| decode(bytes, opts).map(|_| ()).map_err(|e| e.code));
    let (_, c2) = measure(|| SibFile::read(bytes, &limits).map(|f| f.frames().len()));
    let (_, c3) = measure(|| decode(bytes, opts.with_recovery(Recovery::ResumeAtAnchor)).map(|_| ()));
    let mut stream_peak = 0;
    for piece in [1usize, 4096] {
        let (_, c) = measure(|| {
            let mut dec = StreamDecoder::new(opts);
            let mut frames = 0u64;
            for p in bytes.chunks(piece) {
                if dec.feed(p, &mut |ev| frames += matches!(ev, Event::Frame { .. }) as u64).is_err() {
                    break;
                }
            }
            let _ = dec.finish();
            frames
        });
        stream_peak = stream_peak.max(c.peak);
    }
    Peaks { result: r, whole: c1.peak.max(c2.peak), stream: stream_peak, recovery: c3.peak }
}

/// The bound of the brief: 64 bytes per input byte plus a small constant.
fn bound(len: usize) -> u64 {
    64 * len as u64 + (64 << 10)
}

#[test]
fn hostile_declarations_cannot_make_a_reader_allocate_beyond_its_limits() {
    let small = Limits::small();
    let default = Limits::default();
    // (name, bytes, limits, expected error)
    let mut cases: Vec<(&str, Vec<u8>, Limits, ErrorCode)> = vec![
        // Frame total and DOFs at the limits, no segments: nothing is reserved for n * M.
        ("max frames, no segments", file(&[&head(8, default.max_frames, 16, 16, 0, 1), &done()]), default, ErrorCode::FrameCount),
        ("max dofs x 2^18 frames (1 GiB), no segments", file(&[&head(8, 1 << 18, 1024, 0, 0, 1), &done()]), default, ErrorCode::FrameCount),
        ("max dofs x 2^18 frames, input ends", file(&[&head(8, 1 << 18, 1024, 1024, 0, 65535)]), default, ErrorCode::Truncated),
        ("frame total over the limit", file(&[&head(8, default.max_frames + 1, 1, 1, 0, 1), &done()]), default, ErrorCode::LimitExceeded),
        ("decoded size over the limit", file(&[&head(8, 60_000, 300, 1, 0, 1), &done()]), small, ErrorCode::LimitExceeded),
        ("source dofs over the limit", file(&[&head(8, 2, 2000, 0, 0, 1), &done()]), default, ErrorCode::LimitExceeded),
        // Chunk lengths: 4 GiB, and exactly the limit with almost nothing present.
        ("chunk length 4 GiB", file(&[&[0xFF, 0xFF, 0xFF, 0xFF], b"HEAD"]), default, ErrorCode::LimitExceeded),
        (
            "chunk length at the limit, 8 bytes present",
            {
                let mut v = file(&[&head(8, 3, 2, 2, 0, 2)]);
                v.extend_from_slice(&default.max_chunk_bytes.to_le_bytes());
                v.extend_from_slice(b"SEGM12345678");
                v
            },
            default,
            ErrorCode::Truncated,
        ),
        (
            "ancillary chunk at the limit, input ends",
            {
                let mut v = file(&[&head(8, 3, 2, 2, 0, 2)]);
                v.extend_from_slice(&small.max_chunk_bytes.to_le_bytes());
                v.extend_from_slice(b"zzzz");
                v
            },
            small,
            ErrorCode::Truncated,
        ),
        // Tables: 2^16 entries declared, none present.
        ("table_len 65536, empty table", file(&[&head(16, 3, 2, 2, 0, 2), &segm(1, 2, 0, 0, 65536, &[]), &done()]), default, ErrorCode::BadLength),
        ("table_len 2^32-1", file(&[&head(16, 3, 2, 2, 0, 2), &segm(1, 2, 1, 0, u32::MAX, &[]), &done()]), default, ErrorCode::BadTableLen),
        // Rows: a segment claiming 65535 rows of a wide sparse layout, 4 bytes present.
        (
            "row_count 65535, rows missing",
            file(&[&head(16, 65536, 1024, 1024, 0, 65535), &segm(1, 65535, 1, 0, 0, &[0; 4]), &done()]),
            default,
            ErrorCode::BadLength,
        ),
        ("row_count wrong", file(&[&head(8, 65536, 4, 4, 0, 65535), &segm(1, 65534, 1, 0, 0, &[]), &done()]), default, ErrorCode::BadRowCount),
        // skel: joint counts over the limit and at the limit with no records.
        ("skel joints 65535", file(&[&head(8, 1, 4, 0, 0, 1), &chunk(b"skel", &[0, 0, 0xFF, 0xFF, 0, 0, 0, 0]), &done()]), default, ErrorCode::LimitExceeded),
        (
            "skel joints at the limit, no records",
            file(&[&head(8, 1, 4, 0, 0, 1), &chunk(b"skel", &[0, 0, 0x00, 0x04, 0, 0, 0, 0]), &done()]),
            default,
            ErrorCode::BadSkeleton,
        ),
    ];
    // Many empty ancillary chunks (each is skipped and costs nothing to keep).
    let mut many = file(&[&head(8, 1, 4, 0, 0, 1)]);
    for _ in 0..5000 {
        many.extend_from_slice(&chunk(b"zzzz", &[]));
    }
    many.extend_from_slice(b"\0\0");
    cases.push(("5000 empty ancillary chunks, input ends", many, default, ErrorCode::Truncated));
    for (name, bytes, limits, code) in cases {
        let p = peak_of_all_readers(&bytes, limits);
        assert_eq!(p.result, Err(code), "{name}");
        let b = bound(bytes.len());
        eprintln!("{name}: {} input bytes, peak {} B whole-buffer, {} B streaming, {} B recovery; bound {b}", bytes.len(), p.whole, p.stream, p.recovery);
        assert!(p.whole <= b, "{name}: a whole-buffer reader allocated {} bytes for a {}-byte input (bound {b})", p.whole, bytes.len());
        assert!(p.stream <= b, "{name}: the streaming decoder allocated {} bytes (bound {b})", p.stream);
        // Recovery mode returns n rows even when frames are lost: its output is
        // 4 * n * M bytes, which the limits bound (the vector may double once).
        assert!(p.recovery <= 2 * limits.max_decoded_bytes + b, "{name}: recovery mode allocated {} bytes", p.recovery);
    }
}

#[test]
fn output_expansion_is_bounded_by_max_decoded_bytes_and_streaming_by_one_chunk() {
    // A segment with no coded columns costs 24 bytes and reconstructs n_d whole
    // frames: the output of a tiny file may be large, but never over
    // max_decoded_bytes (times 2 for the output vector's growth), and a streaming
    // decoder that does not keep frames needs one chunk plus the pose.
    let limits = Limits::small().with_max_decoded_bytes(8 << 20);
    let m = 300u16;
    let n = (limits.max_decoded_bytes / (4 * m as u64)) as u32;
    let nd = 65535u16;
    let mut parts = vec![head(8, n, m, 0, 0, nd)];
    let mut first = 1u32;
    while first < n {
        let rows = (nd as u32).min(n - first) as u16;
        parts.push(segm(first, rows, 0, 0, 0, &[]));
        first += rows as u32;
    }
    parts.push(done());
    let refs: Vec<&[u8]> = parts.iter().map(|p| &p[..]).collect();
    let bytes = file(&refs);
    let p = peak_of_all_readers(&bytes, limits);
    assert_eq!(p.result, Ok(()));
    eprintln!(
        "{}-byte file decodes to {} bytes: peak {} B whole-buffer, {} B streaming, {} B recovery",
        bytes.len(),
        4 * n as u64 * m as u64,
        p.whole,
        p.stream,
        p.recovery
    );
    assert!(p.whole.max(p.recovery) <= 2 * limits.max_decoded_bytes + bound(bytes.len()), "whole-buffer peak {}", p.whole);
    assert!(p.stream <= bound(bytes.len()) + 16 * m as u64, "streaming peak {}", p.stream);
    // One more frame is over the limit and is refused before any output.
    let mut over = bytes.clone();
    let at = 16 + 12;
    over[at..at + 4].copy_from_slice(&(n + 1).to_le_bytes());
    fix_crcs(&mut over);
    let p = peak_of_all_readers(&over, limits);
    assert_eq!(p.result, Err(ErrorCode::LimitExceeded));
    assert!(p.whole.max(p.stream).max(p.recovery) <= bound(over.len()), "over-limit peak {}", p.whole);
}

#[test]
fn decode_into_allocates_nothing_in_proportion_to_the_output() {
    let bytes = golden_files().into_iter().max_by_key(|b| b.len()).unwrap();
    let h = read_header(&bytes, &Limits::default()).unwrap();
    let mut out = vec![0f32; h.frame_count as usize * h.source_dofs as usize];
    let (r, cost) = measure(|| decode_into(&bytes, &mut out, strict()).map(|_| ()));
    r.unwrap();
    assert!(cost.peak <= bound(bytes.len()), "decode_into peak {}", cost.peak);
}

// ---------------------------------------------------------------------------------
// Linear work.

/// Work of one reader run on an input: allocator calls, bytes allocated, events.
#[derive(Debug, Clone, Copy)]
struct Work {
    input: usize,
    calls: u64,
    total: u64,
    events: u64,
}

fn work_of(bytes: &[u8], piece: usize) -> Work {
    let opts = DecoderOptions::default().with_limits(Limits::default()).with_recovery(Recovery::Strict);
    let (events, cost) = measure(|| {
        let mut dec = StreamDecoder::new(opts);
        let mut events = 0u64;
        for p in bytes.chunks(piece) {
            dec.feed(p, &mut |_| events += 1).unwrap();
        }
        dec.finish().unwrap();
        events
    });
    let (_, whole) = measure(|| decode(bytes, opts).unwrap());
    let (_, model) = measure(|| SibFile::read(bytes, &Limits::default()).unwrap().frames());
    Work { input: bytes.len(), calls: cost.calls + whole.calls + model.calls, total: cost.total + whole.total + model.total, events }
}

/// Work at k, 2k, 4k, ... copies must grow linearly: the per-input-byte cost at the
/// largest size may not exceed the cost at the smallest by more than 25% (plus
/// slack for the constant part), and events exactly track the pattern count.
fn assert_linear(name: &str, build: impl Fn(usize) -> Vec<u8>) {
    let ks = [64usize, 128, 256, 512, 1024, 2048];
    for piece in [1usize, 5, 1 << 20] {
        let works: Vec<Work> = ks.iter().map(|&k| work_of(&build(k), piece)).collect();
        let per = |w: &Work, x: u64| x as f64 / w.input as f64;
        let (first, last) = (works[0], works[works.len() - 1]);
        eprintln!("{name}, pieces of {piece}: {works:?}");
        assert!(per(&last, last.calls) <= 1.25 * per(&first, first.calls) + 0.01, "{name}: allocator calls grow faster than the input: {works:?}");
        assert!(per(&last, last.total) <= 1.25 * per(&first, first.total) + 1.0, "{name}: bytes allocated grow faster than the input: {works:?}");
        // Events per pattern copy are constant.
        let e = |w: &Work, k: usize| (w.events as f64 - 3.0) / k as f64;
        assert!((e(&last, ks[ks.len() - 1]) - e(&first, ks[0])).abs() < 0.1, "{name}: events are not linear: {works:?}");
    }
}

#[test]
fn decoding_work_is_linear_in_the_input() {
    // Many one-row dense segments.
    assert_linear("one-row dense segments", |k| {
        let mut parts = vec![head(8, k as u32 + 1, 6, 6, 2, 1)];
        let row: Vec<u8> = [0.25f32.to_le_bytes(), (-0.25f32).to_le_bytes()].concat().into_iter().chain([0, 1, 0, 1]).collect();
        let table: Vec<u8> = [0.5f32, -0.5].iter().flat_map(|v| v.to_le_bytes()).collect();
        for s in 0..k {
            parts.push(segm(1 + s as u32, 1, 0, 0, 2, &[&table[..], &row[..]].concat()));
        }
        parts.push(done());
        file(&parts.iter().map(|p| &p[..]).collect::<Vec<_>>())
    });
    // One sparse segment with k rows, every column present.
    assert_linear("one long sparse segment", |k| {
        let mut rest: Vec<u8> = [0.5f32, -0.5].iter().flat_map(|v| v.to_le_bytes()).collect();
        for _ in 0..k {
            rest.extend_from_slice(&[0x3F, 0, 0, 0x80, 0x3F, 0, 0, 0x80, 0xBF, 1, 0, 1, 0]);
        }
        let parts = [head(8, k as u32 + 1, 6, 6, 2, k as u16), segm(1, k as u16, 1, 0, 2, &rest), done()];
        file(&parts.iter().map(|p| &p[..]).collect::<Vec<_>>())
    });
    // k skipped ancillary chunks between two segments.
    assert_linear("ancillary chunks", |k| {
        let mut parts = vec![head(8, 1, 3, 0, 0, 1)];
        for i in 0..k {
            parts.push(chunk(b"abcd", &[i as u8; 3]));
        }
        parts.push(done());
        file(&parts.iter().map(|p| &p[..]).collect::<Vec<_>>())
    });
}

// ---------------------------------------------------------------------------------
// The baseline codec's reader (src/baseline), for completeness.

#[test]
fn baseline_reader_allocates_within_its_declared_bound() {
    use sibap_research::baseline::{self, FIXED_HEADER_LEN, MAGIC, MAX_VALUES, VALUES_PER_BODY_BYTE, VERSION};
    let stream = |frames: u32, dofs: u32, body: &[u8]| {
        let mut v = MAGIC.to_vec();
        v.push(VERSION);
        v.extend_from_slice(&frames.to_le_bytes());
        v.extend_from_slice(&dofs.to_le_bytes());
        v.extend_from_slice(&1.0f32.to_le_bytes());
        assert_eq!(v.len(), FIXED_HEADER_LEN);
        for _ in 0..dofs {
            v.extend_from_slice(&1.0f32.to_le_bytes());
        }
        v.extend_from_slice(body);
        v
    };
    let body = sibap_fuzzing::noise(7, 64);
    // Counts over what the body can carry, or over MAX_VALUES: refused before allocating.
    for (frames, dofs) in [(u32::MAX, 1u32), ((VALUES_PER_BODY_BYTE * 64 + 1) as u32, 1), (1 << 20, 1 << 10)] {
        let bytes = stream(frames, dofs.min(64), &body);
        let (r, cost) = measure(|| baseline::decode(&bytes).map(|d| d.values.len()));
        assert!(r.is_err(), "{frames} x {dofs}");
        assert!(cost.peak <= bound(bytes.len()), "{frames} x {dofs}: peak {}", cost.peak);
    }
    // At the bound the values are allocated (zeroed) up front: VALUES_PER_BODY_BYTE
    // values per body byte, never more than MAX_VALUES. decode_into needs no more
    // than the caller's buffer.
    let bytes = stream((VALUES_PER_BODY_BYTE * 64) as u32, 1, &body);
    let (r, cost) = measure(|| baseline::decode(&bytes).map(|d| d.values.len()));
    eprintln!("baseline: {}-byte stream declaring {} values: {r:?}, peak {} B", bytes.len(), VALUES_PER_BODY_BYTE * 64, cost.peak);
    assert!(cost.peak <= (4 * VALUES_PER_BODY_BYTE * body.len()) as u64 + bound(bytes.len()));
    assert!(cost.peak <= 4 * MAX_VALUES as u64);
    let mut out = vec![0f32; VALUES_PER_BODY_BYTE * 64];
    let (_, cost) = measure(|| baseline::decode_into(&bytes, &mut out).is_ok());
    assert!(cost.peak <= bound(bytes.len()), "baseline decode_into peak {}", cost.peak);
}

// ---------------------------------------------------------------------------------
// The motion text readers (src/motion): declared counts are never used to allocate.

#[test]
fn motion_readers_do_not_allocate_from_declared_counts() {
    use sibap_motion::{bap, bvh};
    let bvh_text = "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n End Site\n {\n OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 4000000000\nFrame Time: 0.01\n1 2 3\n";
    let mask: String = std::iter::once("1").chain(std::iter::repeat_n("0", 185)).collect::<Vec<_>>().join(" ");
    let bap_text = format!("3.1 x 10 4000000000\n{mask}\n0 1745\n");
    for (name, text) in [("BVH", bvh_text.to_string()), ("BAP", bap_text)] {
        let (r, cost) = measure(|| match name {
            "BVH" => bvh::parse(&text, "x.bvh").map(|m| m.values.len()),
            _ => bap::parse(&text, "x.bap").map(|m| m.values.len()),
        });
        eprintln!("{name} declaring 4e9 frames ({} bytes): {:?}, peak {} B", text.len(), r.as_ref().map_err(|e| e.to_string()), cost.peak);
        assert!(r.is_err(), "{name}: a file with fewer frames than declared was accepted");
        assert!(cost.peak <= bound(text.len()), "{name}: peak {} for a {}-byte file", cost.peak, text.len());
    }
}

#[test]
fn motion_reading_work_is_linear_in_the_input() {
    use sibap_motion::{bap, bvh};
    let bvh_of = |k: usize| {
        let mut t = format!("HIERARCHY\nROOT a\n{{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n End Site\n {{\n OFFSET 0 1 0\n }}\n}}\nMOTION\nFrames: {k}\nFrame Time: 0.01\n");
        for i in 0..k {
            t.push_str(&format!("{i} 2.5 -3\n"));
        }
        t
    };
    let bap_of = |k: usize| {
        let mask: String = std::iter::once("1").chain(std::iter::repeat_n("0", 185)).collect::<Vec<_>>().join(" ");
        let mut t = format!("3.1 x 10 {k}\n");
        for i in 0..k {
            t.push_str(&format!("{mask}\n{i} {}\n", i * 3));
        }
        t
    };
    for (name, build) in [("BVH", &bvh_of as &dyn Fn(usize) -> String), ("BAP", &bap_of)] {
        let costs: Vec<(usize, Cost)> = [64usize, 256, 1024, 4096]
            .iter()
            .map(|&k| {
                let text = build(k);
                let (r, c) = measure(|| match name {
                    "BVH" => bvh::parse(&text, "x.bvh").map(|m| m.values.len()),
                    _ => bap::parse(&text, "x.bap").map(|m| m.values.len()),
                });
                assert!(r.is_ok(), "{name} {k}: {:?}", r.map_err(|e| e.to_string()));
                (text.len(), c)
            })
            .collect();
        eprintln!("{name}: {costs:?}");
        let per = |(len, c): &(usize, Cost), x: fn(&Cost) -> u64| x(c) as f64 / *len as f64;
        let (first, last) = (&costs[0], &costs[costs.len() - 1]);
        assert!(per(last, |c| c.calls) <= 1.25 * per(first, |c| c.calls) + 0.01, "{name}: allocator calls grow faster than the input");
        assert!(per(last, |c| c.total) <= 1.25 * per(first, |c| c.total) + 1.0, "{name}: bytes allocated grow faster than the input");
        assert!(last.1.peak <= bound(last.0), "{name}: peak {}", last.1.peak);
    }
}

/// Every reader agrees on a file that is only part of the signature: `TRUNCATED` at
/// the file length for a proper prefix, `BAD_SIGNATURE` at 0 for a wrong byte (spec
/// 3.1). `inspect` once put its framing pass's `BAD_SIGNATURE` first.
#[test]
fn a_partial_signature_is_truncated_for_every_reader() {
    let sig = [0x8Au8, b'S', b'I', b'B', 0x0D, 0x0A, 0x1A, 0x0A];
    for len in 0..8 {
        let want = (sibap::ErrorCode::Truncated, len as u64);
        let d = sibap::decode(&sig[..len], sibap::DecoderOptions::default()).unwrap_err();
        assert_eq!((d.code, d.offset), want, "decode, {len} bytes");
        let i = sibap::inspect::inspect(&sig[..len]).error.expect("an error");
        assert_eq!((i.code, i.offset), want, "inspect, {len} bytes");
        let (_, l) = sibap::decoder::list_chunks(&sig[..len], &sibap::Limits::default());
        let l = l.expect("an error");
        assert_eq!((l.code, l.offset), want, "list_chunks, {len} bytes");
        if len > 0 {
            let mut bad = sig[..len].to_vec();
            bad[len - 1] ^= 0x20;
            let i = sibap::inspect::inspect(&bad).error.expect("an error");
            assert_eq!((i.code, i.offset), (sibap::ErrorCode::BadSignature, 0), "a wrong byte {len}");
        }
    }
}
