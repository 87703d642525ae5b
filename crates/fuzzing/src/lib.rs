//! The property checks behind the fuzz targets (`fuzz/`), shared with their replay
//! as an ordinary test (`tests/fuzz_replay.rs`), so that a committed seed or
//! regression input is checked by exactly the code the fuzzer ran.
//!
//! Every function takes the raw fuzzer input, never fails and never returns a value:
//! a violated property is a panic (an `assert!`), which libFuzzer reports as a crash
//! and `cargo test` as a failure. The input layout of each target is documented on
//! its function; `fuzz/README.md` lists the targets and how to run them.
//!
//! | target | property |
//! |---|---|
//! | [`decode`] | no panic on any bytes; an accepted file has `n * M` finite values within the limits; `decode_into`, `read_header`, the streaming decoder, recovery mode and the validator agree with it; each keeps to its peak-heap bound ([`MemoryBound`], spec 7.2); with the `simd` feature, SIMD and scalar decodes agree |
//! | [`stream_split`] | feeding the bytes in any pieces gives the same events and the same result (frames or error code and offset) as one whole buffer |
//! | [`differential`] | the nom decoder and the binrw model give the same header, skeleton and frames bit for bit, or the same error code and offset |
//! | [`structured`] | every synthesized valid model (dense, sparse and predictive segments, mode 2 and mode 3; hostile mode-2 shapes and deep skeletons behind a first byte >= [`HOSTILE_STRUCTURED`], hostile mode-3 shapes behind `0xD0..=0xD7`, [`HOSTILE_PREFIX_STRUCTURED`]) round-trips exactly; mutated ones (stream faults of spec 5.4.4 among them, [`gen::stream_fault`]) never panic, the readers agree, and a stream fault alone gets the spec's error |
//! | [`encode`] | arbitrary small motions (deep chains past the joint limit behind a first byte >= [`DEEP_ENCODE`]) encode without panic into valid, self-consistent files that keep the goal's promise, within the encoder's own memory estimate |
//! | [`motion_text`] | arbitrary text into the ASF/AMC, BVH and BAP readers: no panic, well-formed motions, exact write/read round trips |
//!
//! Also here, for the seed generator and `tests/robustness.rs`: [`golden_files`]
//! (small valid files covering every feature of the format), [`hostile_files`] and
//! [`prefix_seed_files`] (the mode-3 seeds), [`fix_crcs`],
//! [`chunk`], and the comparable reader results [`via_decoder`], [`via_model`],
//! [`via_stream`].

pub mod alloc;
mod compact;
pub mod gen;
pub mod synth;

use arbitrary::Unstructured;
pub use compact::compact;

use crate::synth::arbitrary_file;
use sibap::decoder::list_chunks;
use sibap::format::FileHeader;
use sibap::inspect::inspect;
use sibap::Skeleton;
use sibap::{decode_into, read_header, DecodeIntoError, DecoderOptions, ErrorCode, Event, Limits, Recovery, SibError, SibFile, StreamDecoder};

/// A target's check: panics when the property fails on the input.
pub type Check = fn(&[u8]);

/// Every target, by the name of its `fuzz/fuzz_targets/<name>.rs`.
pub const TARGETS: &[(&str, Check)] = &[
    ("decode", decode),
    ("stream_split", stream_split),
    ("differential", differential),
    ("structured", structured),
    ("encode", encode),
    ("motion_text", motion_text),
    ("compact", compact),
];

/// The limits of the `decode` target: [`Limits::small`].
pub fn decode_limits() -> Limits {
    Limits::small()
}

/// The limits of the comparing targets: [`Limits::small`] with at most 4 MiB of
/// decoded output, so one execution stays fast even when a tiny file legitimately
/// expands (a segment with no coded columns emits whole frames from 12 bytes).
pub fn compare_limits() -> Limits {
    Limits::small().with_max_decoded_bytes(4 << 20)
}

/// The result of a reader, comparable across readers: the frames as raw bits, or
/// the error code and offset (the message is free text and not compared).
pub type Outcome = Result<Vec<u32>, (ErrorCode, u64)>;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn key(e: &SibError) -> (ErrorCode, u64) {
    (e.code, e.offset)
}

/// Recompute the CRC of every chunk whose framing is intact, so that a deliberate
/// change is seen by the field checks rather than by the checksum. Stops at the
/// first chunk that runs past the end.
pub fn fix_crcs(bytes: &mut [u8]) {
    // A compact file (spec 14) has one CRC, over everything before its last 4 bytes.
    if sibap::compact::is_compact(bytes) {
        if let Some(end) = bytes.len().checked_sub(sibap::compact::CRC_BYTES).filter(|&e| e > sibap::compact::MAGIC.len()) {
            let crc = crc32fast::hash(&bytes[..end]);
            bytes[end..].copy_from_slice(&crc.to_le_bytes());
        }
        return;
    }
    let mut at = 8usize;
    while at + 12 <= bytes.len() {
        let len = u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as usize;
        if len > bytes.len() - at - 12 {
            break;
        }
        let crc = crc32fast::hash(&bytes[at + 4..at + 8 + len]);
        bytes[at + 8 + len..at + 12 + len].copy_from_slice(&crc.to_le_bytes());
        at += 12 + len;
    }
}

/// One framed chunk: length, type, payload, CRC.
pub fn chunk(chunk_type: &[u8; 4], payload: &[u8]) -> Vec<u8> {
    let mut v = (payload.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(chunk_type);
    v.extend_from_slice(payload);
    let mut h = crc32fast::Hasher::new();
    h.update(chunk_type);
    h.update(payload);
    v.extend_from_slice(&h.finalize().to_le_bytes());
    v
}

// ---------------------------------------------------------------------------------
// Golden files: small valid files for seeds and exhaustive tests.

/// A deterministic byte stream (xorshift64*), so generated seeds and test files are
/// the same on every run.
pub fn noise(seed: u64, len: usize) -> Vec<u8> {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..len)
        .map(|_| {
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
        })
        .collect()
}

/// The features of a model that [`golden_files`] covers. The `predictive-*` ones are
/// mode 2's (rANS) and the `prefix-*` ones mode 3's, so that neither mode's coverage
/// is taken for the other's.
pub fn features(f: &SibFile) -> Vec<&'static str> {
    use sibap::format::{CodingMode, Profile};
    use sibap::predictive::{ColumnCoding, ResidualCoder};
    let h = &f.header;
    let bodies: Vec<(ResidualCoder, &[ColumnCoding], &[i32])> = f
        .segments
        .iter()
        .filter_map(|s| match &s.body {
            sibap::SegmentBody::Predictive { columns, residuals, coder, .. } => Some((*coder, &columns[..], &residuals[..])),
            _ => None,
        })
        .collect();
    let of = |coder: ResidualCoder| bodies.iter().filter(move |b| b.0 == coder);
    let long_escape = |coder| of(coder).any(|(_, _, q)| q.iter().any(|q| q.unsigned_abs() >= 1 << 16));
    let model_zero = |coder| of(coder).any(|(_, c, _)| c.iter().any(|c| c.model == 0));
    // Mode 3: an escape (a code and raw bits), and a coded column with a run of at
    // least 16 zeros (the run-of-16 symbol).
    // (A model-0 column's residuals are all 0.)
    let escape = of(ResidualCoder::Prefix).any(|(_, _, q)| q.iter().any(|q| q.unsigned_abs() > 15));
    let run_16 = of(ResidualCoder::Prefix).any(|(_, c, q)| {
        (0..c.len()).filter(|&j| c[j].model != 0).any(|j| {
            let mut run = 0;
            q.iter().skip(j).step_by(c.len()).any(|&q| {
                run = if q == 0 { run + 1 } else { 0 };
                run >= 16
            })
        })
    });
    let mode = |m: CodingMode| f.segments.iter().any(|s| s.mode() == m);
    let anchored = |m: CodingMode| f.segments.iter().any(|s| s.mode() == m && s.anchor.is_some());
    let checks: [(bool, &'static str); 26] = [
        (mode(CodingMode::Dense), "dense"),
        (mode(CodingMode::Sparse), "sparse"),
        (f.segments.iter().any(|s| s.anchor.is_some()), "anchor"),
        (f.segments.is_empty(), "single-frame"),
        (f.skeleton.is_some(), "skel"),
        (!f.ancillary.is_empty(), "ancillary"),
        (h.index_bits > 8, "two-byte-index"),
        (h.index_bits < 8, "narrow-index"),
        (h.coded_dofs() == 0, "no-coded-dofs"),
        (h.coded_dofs() < h.source_dofs as usize, "uncoded-dofs"),
        (h.fdf > 0, "fdf"),
        (h.fdf as usize == h.coded_dofs() && h.coded_dofs() > 0, "all-float"),
        (h.profile == Profile::Mpeg4Bap, "bap-profile"),
        (h.version_minor != 0, "minor-version"),
        (f.segments.iter().any(|s| s.table.is_empty()), "empty-table"),
        (f.segments.len() > 3, "many-segments"),
        (mode(CodingMode::Predictive), "predictive"),
        (anchored(CodingMode::Predictive), "predictive-anchor"),
        (long_escape(ResidualCoder::Rans), "predictive-long-escape"),
        (model_zero(ResidualCoder::Rans), "predictive-model-0"),
        (mode(CodingMode::PredictivePrefix), "prefix"),
        (anchored(CodingMode::PredictivePrefix), "prefix-anchor"),
        (escape, "prefix-escape"),
        (long_escape(ResidualCoder::Prefix), "prefix-long-escape"),
        (model_zero(ResidualCoder::Prefix), "prefix-model-0"),
        (run_16, "prefix-run-16"),
    ];
    checks.iter().filter(|c| c.0).map(|c| c.1).collect()
}

/// About two dozen small (at most 3000 bytes) valid files built by
/// [`arbitrary_file`] from fixed noise, chosen so that together they cover every
/// feature of [`features`]: the seeds of the file targets and the golden files of
/// the exhaustive tests (`tests/robustness.rs`).
pub fn golden_files() -> Vec<Vec<u8>> {
    let mut covered: Vec<&str> = Vec::new();
    let mut out = Vec::new();
    for seed in 0..4000u64 {
        let data = noise(seed, 2048);
        let Ok(model) = arbitrary_file(&mut Unstructured::new(&data)) else { continue };
        let bytes = model.write().expect("synth models are valid");
        if bytes.len() > 3000 {
            continue;
        }
        let fs = features(&model);
        let adds = fs.iter().any(|f| !covered.contains(f));
        if adds || (out.len() < 24 && seed % 97 == 0) {
            covered.extend(fs);
            out.push(bytes);
        }
    }
    out
}

/// The mode-3 (SIB 1.4) seeds of the file targets, by name, each at most 64 KiB:
/// the [`golden_files`] that hold a mode-3 segment (`prefix-synth-NN`, `NN` its index
/// there); one small file per mode-3 stream fault of [`gen::stream_fault`]
/// (`prefix-fault-<kind>`: cut short, cut inside an escape's raw bits, a padding bit
/// set, a trailing byte, a run past the last row, no stream, a bit flipped), each
/// rejected as its name says; and [`prefix_hostile_files`]. Deterministic: the seed
/// writer (`crates/fuzzing/tests/seeds.rs`) writes them into `fuzz/seeds/`.
pub fn prefix_seed_files() -> Vec<(String, Vec<u8>)> {
    use gen::StreamFaultKind as K;
    use sibap::format::CodingMode;
    let mut out: Vec<(String, Vec<u8>)> = golden_files()
        .into_iter()
        .enumerate()
        .filter(|(_, b)| SibFile::read(b, &Limits::default()).is_ok_and(|f| f.segments.iter().any(|s| s.mode() == CodingMode::PredictivePrefix)))
        .map(|(i, b)| (format!("prefix-synth-{i:02}"), b))
        .collect();
    let kinds = [
        (K::Truncated, "truncated"),
        (K::RawBitsCut, "raw-bits-cut"),
        (K::PaddingBit, "padding-bit"),
        (K::TrailingBytes, "trailing-bytes"),
        (K::RunPastLastRow, "run-past-last-row"),
        (K::WrongLength, "no-stream"),
        (K::BitFlip, "bit-flip"),
    ];
    let mut found: Vec<Option<Vec<u8>>> = vec![None; kinds.len()];
    for seed in 0..20_000u64 {
        if found.iter().all(Option::is_some) {
            break;
        }
        let data = noise(0x5EED_3000 + seed, 2048);
        let mut u = Unstructured::new(&data);
        let Ok(model) = synth::arbitrary_predictive_file(&mut u, sibap::predictive::ResidualCoder::Prefix) else { continue };
        let Ok(bytes) = model.write() else { continue };
        let Ok(Some(fault)) = gen::stream_fault(&mut u, &model, &bytes) else { continue };
        let mode3 = model.segments[fault.segment].mode() == CodingMode::PredictivePrefix;
        // Small files whose fault is a real one (a truncation that empties the stream
        // is the no-stream seed's job; a bit flip that still decodes teaches nothing).
        let empty_cut = fault.kind == K::Truncated && fault.expected.is_some_and(|(c, _)| c == ErrorCode::BadLength);
        let k = kinds.iter().position(|(k, _)| *k == fault.kind).expect("every kind is listed");
        if !mode3 || empty_cut || fault.bytes.len() > 2000 || found[k].is_some() || sibap::decode(&fault.bytes, DecoderOptions::default()).is_ok() {
            continue;
        }
        found[k] = Some(fault.bytes);
    }
    for ((_, name), bytes) in kinds.iter().zip(found) {
        out.push((format!("prefix-fault-{name}"), bytes.unwrap_or_else(|| panic!("no small file with a mode-3 stream fault {name}"))));
    }
    out.extend(prefix_hostile_files());
    out
}

// ---------------------------------------------------------------------------------
// Event logs: what a streaming decoder reported, in a comparable form.

/// One decoder event, owned. Frames are kept as a CRC-32 of their bits so that a
/// log of a large (legitimately expanding) file stays small.
#[derive(Clone, Debug, PartialEq)]
pub enum LoggedEvent {
    Header(FileHeader),
    Skeleton(Skeleton, Vec<u8>),
    Frame { index: u32, len: usize, crc: u32 },
    Lost { first_frame: u32, count: u32 },
    Skipped { chunk_type: [u8; 4], offset: u64, length: u32 },
    End,
}

fn frame_event(index: u32, values: &[f32]) -> LoggedEvent {
    let mut h = crc32fast::Hasher::new();
    for v in values {
        h.update(&v.to_bits().to_le_bytes());
    }
    LoggedEvent::Frame { index, len: values.len(), crc: h.finalize() }
}

fn log_event(log: &mut Vec<LoggedEvent>, ev: Event<'_>) {
    log.push(match ev {
        Event::Header(h) => LoggedEvent::Header(h.clone()),
        Event::Skeleton(s, l) => LoggedEvent::Skeleton(s.clone(), l.to_vec()),
        Event::Frame { index, values } => frame_event(index, values),
        Event::Lost { first_frame, count } => LoggedEvent::Lost { first_frame, count },
        Event::Skipped { chunk_type, offset, length } => LoggedEvent::Skipped { chunk_type, offset, length },
        Event::End => LoggedEvent::End,
        _ => return, // an event kind added after this log was written
    });
}

/// The events and final result of a streaming decode of `bytes`, fed in pieces of
/// the sizes `pieces` yields (a size of 0 feeds an empty slice); after an error no
/// more is fed, as a caller would. `finish` is called at the end of input.
pub fn stream_log(bytes: &[u8], opts: DecoderOptions, pieces: &mut dyn Iterator<Item = usize>) -> (Vec<LoggedEvent>, Result<(), (ErrorCode, u64)>) {
    let mut dec = StreamDecoder::new(opts);
    let mut log = Vec::new();
    let mut rest = bytes;
    let mut empty_feeds = 0usize;
    while !rest.is_empty() {
        let mut n = pieces.next().unwrap_or(rest.len()).min(rest.len());
        if n == 0 {
            // Bound the empty feeds so a pathological size list still terminates.
            empty_feeds += 1;
            if empty_feeds > 64 {
                n = 1;
            }
        }
        let (piece, tail) = rest.split_at(n);
        rest = tail;
        if let Err(e) = dec.feed(piece, &mut |ev| log_event(&mut log, ev)) {
            // A failed decoder stays failed, with the same error.
            let again = dec.feed(rest, &mut |_| panic!("a failed decoder emitted an event"));
            assert_eq!(again.as_ref().map_err(key), Err(key(&e)), "a failed decoder must stay failed");
            assert_eq!(dec.finish().map_err(|e| key(&e)), Err(key(&e)), "finish after a failure must repeat it");
            return (log, Err(key(&e)));
        }
    }
    let end = dec.finish().map_err(|e| key(&e));
    assert_eq!(end.is_ok(), dec.is_done(), "finish succeeds exactly when DONE was read");
    (log, end)
}

/// Whole-buffer streaming: one `feed` of all bytes, then `finish`.
pub fn whole_log(bytes: &[u8], opts: DecoderOptions) -> (Vec<LoggedEvent>, Result<(), (ErrorCode, u64)>) {
    stream_log(bytes, opts, &mut std::iter::once(bytes.len()))
}

/// The nom decoder's result ([`sibap::decode`]), comparable.
pub fn via_decoder(bytes: &[u8], limits: Limits) -> Outcome {
    sibap::decode(bytes, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict)).map(|d| bits(&d.frames)).map_err(|e| key(&e))
}

/// The binrw model's result ([`SibFile::read`] then [`SibFile::frames`]), comparable.
pub fn via_model(bytes: &[u8], limits: Limits) -> Outcome {
    SibFile::read(bytes, &limits).map(|f| bits(&f.frames())).map_err(|e| key(&e))
}

/// The streaming decoder fed in pieces of the given sizes (cycled; 0 counts as 1),
/// comparable.
pub fn via_stream(bytes: &[u8], pieces: &[usize], limits: Limits) -> Outcome {
    let mut dec = StreamDecoder::new(DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict));
    let mut frames = Vec::new();
    let mut rest = bytes;
    let mut k = 0;
    while !rest.is_empty() {
        let n = pieces.get(k % pieces.len().max(1)).copied().unwrap_or(1).clamp(1, rest.len());
        k += 1;
        let (piece, tail) = rest.split_at(n);
        rest = tail;
        dec.feed(piece, &mut |ev| {
            if let Event::Frame { values, .. } = ev {
                frames.extend(values.iter().map(|v| v.to_bits()));
            }
        })
        .map_err(|e| key(&e))?;
    }
    dec.finish().map_err(|e| key(&e))?;
    Ok(frames)
}

// ---------------------------------------------------------------------------------
// decode

/// Target `decode`: the input is a SIB file, checked as it is and with its CRCs
/// repaired ([`with_fixed_crcs`]). The whole-buffer decoder with
/// [`decode_limits`] must not panic; an accepted file has exactly `n * M` finite
/// values, within `max_decoded_bytes`; [`read_header`] returns its header;
/// [`decode_into`] gives the same values or the same error; recovery mode accepts
/// every file strict mode accepts, with the same frames, and always returns `n`
/// rows when it succeeds. The inspection helpers must not panic either, and the
/// validator (`sibap validate`) must report the decoder's verdict and error.
pub fn decode(data: &[u8]) {
    with_fixed_crcs(data, decode_checks);
}

/// Run `check` on `data`, and once more with every CRC repaired (when that changes
/// anything): random mutations almost never keep a CRC right, and this lets the
/// fuzzer reach the field checks behind it.
pub fn with_fixed_crcs(data: &[u8], check: impl Fn(&[u8])) {
    check(data);
    let mut fixed = data.to_vec();
    fix_crcs(&mut fixed);
    if fixed != data {
        check(&fixed);
    }
}

/// The memory bounds of spec 7.2 and issue 16 for one input, as numbers derived from
/// the file (never wall time), checked by [`decode`] with [`alloc::peak_of`] when the
/// binary installed [`alloc::Counting`].
#[derive(Clone, Copy, Debug)]
pub struct MemoryBound {
    /// `4·n·M` of the header when it reads (0 when it does not): the whole-buffer output.
    pub output: usize,
    /// O(input): one chunk buffered (at most the input), and the parsed `skel` model
    /// (a `Joint` per record of at least 32 bytes): 8 bytes per input byte.
    pub input: usize,
    /// O(M) + the decoder's residual cache + a constant: nothing that grows with `n`.
    pub fixed: usize,
}

impl MemoryBound {
    pub fn of(data: &[u8], limits: &Limits) -> MemoryBound {
        let h = read_header(data, limits).ok();
        let (n, m) = h.as_ref().map_or((0, 0), |h| (h.frame_count as usize, h.source_dofs as usize));
        MemoryBound {
            output: 4usize.saturating_mul(n).saturating_mul(m),
            input: 8 * data.len(),
            fixed: alloc::PER_DOF * m + sibap::predictive::RESIDUAL_CACHE_BYTES + alloc::CONSTANT,
        }
    }
    /// A streaming decoder, `decode_into`, `validate`, `inspect`: no output.
    pub fn streaming(&self) -> usize {
        self.input + self.fixed
    }
    /// A whole-buffer decode: its output + the streaming bound.
    pub fn whole(&self) -> usize {
        self.output + self.streaming()
    }
}

/// Assert that `f` peaks within `bound` heap bytes (when allocations are counted).
fn within<T>(what: &str, bound: usize, f: impl FnOnce() -> T) -> T {
    let (peak, out) = alloc::peak_of(f);
    if let Some(peak) = peak {
        assert!(peak <= bound, "{what} peaks at {peak} bytes of heap, over its bound of {bound} bytes (spec 7.2)");
    }
    out
}

/// The streaming decoder fed in pieces of 4 KiB (so a chunk is buffered), events
/// counted only: its result, comparable.
fn stream_count(data: &[u8], opts: DecoderOptions) -> Result<u64, (ErrorCode, u64)> {
    let mut dec = StreamDecoder::new(opts);
    let mut frames = 0u64;
    for piece in data.chunks(4096) {
        dec.feed(piece, &mut |ev| {
            if let Event::Frame { .. } = ev {
                frames += 1
            }
        })
        .map_err(|e| key(&e))?;
    }
    dec.finish().map_err(|e| key(&e))?;
    Ok(frames)
}

fn decode_checks(data: &[u8]) {
    let limits = decode_limits();
    let mem = MemoryBound::of(data, &limits);
    let strict =
        within("the whole-buffer decode", mem.whole(), || sibap::decode(data, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict)));
    // The scalar reference loops against the SIMD kernels (a build with the `simd`
    // feature on an AVX2 machine; elsewhere both run the scalar path).
    #[cfg(feature = "simd")]
    {
        let scalar = sibap::decode(data, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict).with_force_scalar(true));
        match (&strict, &scalar) {
            (Ok(a), Ok(b)) => assert!(bits(&a.frames) == bits(&b.frames), "the SIMD and scalar decodes give different frames"),
            (Err(a), Err(b)) => assert_eq!(key(a), key(b), "the SIMD and scalar decodes fail differently"),
            (a, b) => panic!("SIMD decode {:?}, scalar decode {:?}", a.as_ref().map(|_| ()).map_err(key), b.as_ref().map(|_| ()).map_err(key)),
        }
    }
    // The streaming decoder holds one chunk + O(M), whatever the frame count.
    let streamed = within("the streaming decode (4 KiB pieces)", mem.streaming(), || {
        stream_count(data, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict))
    });
    match (&strict, &streamed) {
        (Ok(d), Ok(frames)) => assert_eq!(*frames, d.header.frame_count as u64, "the streaming decoder emits another number of frames"),
        (Err(e), Err(k)) => assert_eq!(&key(e), k, "the streaming decoder fails differently from decode()"),
        (a, b) => panic!("decode() {:?}, streaming {b:?}", a.as_ref().map(|_| ()).map_err(key)),
    }
    match &strict {
        Ok(d) => {
            let h = &d.header;
            let values = h.frame_count as usize * h.source_dofs as usize;
            assert_eq!(d.frames.len(), values, "an accepted file decodes to n * M values");
            assert!(4 * values as u64 <= limits.max_decoded_bytes, "output over max_decoded_bytes");
            assert!(d.frames.iter().all(|v| v.is_finite()), "an accepted file has only finite values");
            assert_eq!(read_header(data, &limits).as_ref().map_err(key), Ok(h), "read_header differs from decode");
            // decode_into, with the right buffer size, and with a wrong one.
            if values <= 1 << 20 {
                let mut out = vec![f32::NAN; values];
                let r = within("decode_into", mem.streaming(), || {
                    decode_into(data, &mut out, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict))
                });
                assert_eq!(r.as_ref().ok().map(|d| &d.header), Some(h), "decode_into rejects a file decode accepts: {r:?}");
                assert_eq!(bits(&out), bits(&d.frames), "decode_into gives other values than decode");
            }
            let mut short = vec![0f32; values.min(4096).saturating_sub(1)];
            if short.len() != values {
                let r = decode_into(data, &mut short, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict));
                assert!(matches!(r, Err(DecodeIntoError::OutputSize { .. })), "decode_into accepted a wrong buffer size: {r:?}");
            }
        }
        Err(e) => {
            assert!(e.offset <= data.len() as u64, "error offset {} past the input ({} bytes)", e.offset, data.len());
            // decode_into fails the same way (its size check comes after the header).
            if let Ok(h) = read_header(data, &limits) {
                let values = h.frame_count as usize * h.source_dofs as usize;
                if values <= 1 << 20 {
                    let mut out = vec![0f32; values];
                    let r = decode_into(data, &mut out, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict));
                    assert_eq!(r, Err(DecodeIntoError::File(e.clone())), "decode_into fails differently from decode");
                }
            } else {
                let r = decode_into(data, &mut [], DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict));
                match r {
                    Err(DecodeIntoError::File(f)) => assert_eq!(key(&f), key(e), "decode_into fails differently from decode"),
                    other => panic!("decode_into on a file with a bad header: {other:?}"),
                }
            }
        }
    }
    let lenient = within("the whole-buffer decode in recovery mode", mem.whole(), || {
        sibap::decode(data, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::ResumeAtAnchor))
    });
    #[cfg(feature = "simd")]
    {
        let scalar = sibap::decode(data, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::ResumeAtAnchor).with_force_scalar(true));
        assert_eq!(
            lenient.as_ref().map(|d| bits(&d.frames)).map_err(key),
            scalar.as_ref().map(|d| bits(&d.frames)).map_err(key),
            "the SIMD and scalar decodes differ in recovery mode"
        );
    }
    if let Ok(d) = &strict {
        let l = lenient.as_ref().expect("recovery mode rejects a file strict mode accepts");
        assert_eq!(bits(&l.frames), bits(&d.frames), "recovery mode changes the frames of a valid file");
    }
    if let Ok(l) = &lenient {
        let h = &l.header;
        assert_eq!(l.frames.len(), h.frame_count as usize * h.source_dofs as usize, "recovery output must keep n rows");
        assert!(l.frames.iter().all(|v| v.is_finite()), "recovery output has a non-finite value");
    }
    let _ = list_chunks(data, &limits);
    // validate and inspect: the input + a bound that does not grow with the frame
    // count (never the decoded matrix).
    let _ = within("inspect", mem.streaming(), || inspect(data));
    // The validator runs both readers: it must agree with them and never report a
    // disagreement between them.
    // (A compact file, which `sibap::decode` refuses at byte 3, is validated as what
    // it is: its verdict is `compact::decode`'s, and it may hold its expansion.)
    let compact = sibap::compact::is_compact(data);
    let bound = if compact { mem.streaming() + 2 * sibap::compact::expansion_bound(data.len()) } else { mem.streaming() };
    let report = within("validate", bound, || sibap::validator::validate_with(data, &limits));
    let verdict = if compact {
        sibap::compact::decode(data, DecoderOptions::default().with_limits(limits)).map(|_| ())
    } else {
        strict.as_ref().map(|_| ()).map_err(Clone::clone)
    };
    assert_eq!(report.valid, verdict.is_ok(), "the validator and the decoder disagree on validity");
    assert!(report.issues.iter().all(|i| i.code != "E_READERS_DISAGREE"), "the validator reports a reader disagreement: {:?}", report.issues);
    if let Err(e) = &verdict {
        assert!(report.issues.iter().any(|i| i.code == e.code.name() && i.offset == e.offset), "the validator does not report the decoder's error {e}");
    }
}

// ---------------------------------------------------------------------------------
// stream_split

/// The piece sizes of a `stream_split` input. Byte 0: bits 0-3 = number `k` of size
/// bytes that follow, bit 4 = recovery mode, bit 5 = sizes times 16. Bytes
/// `1..1+k`: piece sizes, cycled (0 = an empty feed); no size bytes = one byte at a
/// time. The rest of the input is the file.
///
/// An input that begins with the SIB signature is a bare file (so the conformance
/// vectors serve as seeds without a copy): strict mode, pieces of
/// [`BARE_FILE_PIECES`] bytes, cycled. (A plan's byte 0 is at most 0x3F, the
/// signature's is 0x8A, so the two never overlap.)
#[derive(Clone, Debug)]
pub struct SplitPlan<'a> {
    pub recovery: Recovery,
    pub sizes: Vec<usize>,
    pub file: &'a [u8],
}

/// Piece sizes for a bare SIB file given to `stream_split`: single bytes across
/// the signature and the first chunk header, then sizes that straddle chunk
/// boundaries at varied offsets.
pub const BARE_FILE_PIECES: [usize; 6] = [1, 1, 7, 13, 64, 509];

impl<'a> SplitPlan<'a> {
    pub fn parse(data: &'a [u8]) -> SplitPlan<'a> {
        if data.starts_with(&sibap::format::SIGNATURE) {
            return SplitPlan { recovery: Recovery::Strict, sizes: BARE_FILE_PIECES.to_vec(), file: data };
        }
        let Some((&c, rest)) = data.split_first() else {
            return SplitPlan { recovery: Recovery::Strict, sizes: vec![1], file: &[] };
        };
        let k = ((c & 0x0F) as usize).min(rest.len());
        let scale = if c & 0x20 != 0 { 16 } else { 1 };
        let mut sizes: Vec<usize> = rest[..k].iter().map(|&b| b as usize * scale).collect();
        if sizes.iter().all(|&s| s == 0) {
            sizes.push(1);
        }
        let recovery = if c & 0x10 != 0 { Recovery::ResumeAtAnchor } else { Recovery::Strict };
        SplitPlan { recovery, sizes, file: &rest[k..] }
    }

    /// The input that gives this plan (used to build seeds).
    pub fn encode(recovery: Recovery, sizes: &[u8], file: &[u8]) -> Vec<u8> {
        assert!(sizes.len() <= 15);
        let mut v = vec![sizes.len() as u8 | if recovery == Recovery::ResumeAtAnchor { 0x10 } else { 0 }];
        v.extend_from_slice(sizes);
        v.extend_from_slice(file);
        v
    }
}

/// Target `stream_split`: see [`SplitPlan`] for the input layout; the file is
/// checked as it is and with its CRCs repaired ([`with_fixed_crcs`]). The file fed to a
/// [`StreamDecoder`] in the chosen pieces must give the same events, in the same
/// order, and the same end (success, or error code and offset) as the file fed in
/// one piece; in strict mode both must equal [`sibap::decode`].
pub fn stream_split(data: &[u8]) {
    let plan = SplitPlan::parse(data);
    with_fixed_crcs(plan.file, |file| split_checks(&SplitPlan { file, ..plan.clone() }));
}

fn split_checks(plan: &SplitPlan<'_>) {
    let opts = DecoderOptions::default().with_limits(compare_limits()).with_recovery(plan.recovery);
    let whole = whole_log(plan.file, opts);
    let split = stream_log(plan.file, opts, &mut plan.sizes.iter().copied().cycle());
    assert_eq!(split.1, whole.1, "split feeding ends differently (pieces {:?})", plan.sizes);
    assert_eq!(split.0.len(), whole.0.len(), "split feeding reports a different number of events (pieces {:?})", plan.sizes);
    for (i, (a, b)) in split.0.iter().zip(&whole.0).enumerate() {
        assert_eq!(a, b, "event {i} differs (pieces {:?})", plan.sizes);
    }
    if plan.recovery == Recovery::Strict {
        // decode() is the whole-buffer entry point everyone uses: same result.
        let d = sibap::decode(plan.file, opts);
        match (&d, &whole.1) {
            (Ok(d), Ok(())) => {
                let m = d.header.source_dofs as usize;
                let frames: Vec<LoggedEvent> = whole.0.iter().filter(|e| matches!(e, LoggedEvent::Frame { .. })).cloned().collect();
                let want: Vec<LoggedEvent> = d.frames.chunks(m).enumerate().map(|(i, f)| frame_event(i as u32, f)).collect();
                assert_eq!(frames, want, "decode() frames differ from the streamed frames");
            }
            (Err(e), Err(k)) => assert_eq!(&key(e), k, "decode() fails differently from streaming"),
            (d, w) => panic!("decode() gives {:?}, streaming {w:?}", d.as_ref().map(|_| ()).map_err(key)),
        }
    }
    // Frames come in order, each exactly once, with M values.
    let mut next = 0u32;
    let mut m = None;
    for e in &whole.0 {
        match e {
            LoggedEvent::Header(h) => m = Some(h.source_dofs as usize),
            LoggedEvent::Frame { index, len, .. } => {
                assert_eq!(*index, next, "frames out of order");
                assert_eq!(Some(*len), m, "a frame without M values");
                next += 1;
            }
            LoggedEvent::Lost { first_frame, count } => {
                assert_eq!(*first_frame, next, "lost frames do not start at the next frame");
                next += count;
            }
            _ => {}
        }
    }
}

// ---------------------------------------------------------------------------------
// differential

/// What a reader made of a whole file, comparable across readers.
#[derive(Debug, PartialEq)]
pub struct Reading {
    pub header: FileHeader,
    pub skeleton: Option<(Skeleton, Vec<u8>)>,
    pub frames: Vec<u32>,
}

/// The nom decoder's full reading.
pub fn read_with_decoder(bytes: &[u8], limits: Limits) -> Result<Reading, (ErrorCode, u64)> {
    let opts = DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict);
    sibap::decode_any(bytes, opts).map(|d| Reading { header: d.header, skeleton: d.skeleton, frames: bits(&d.frames) }).map_err(|e| key(&e))
}

/// The binrw model's full reading.
pub fn read_with_model(bytes: &[u8], limits: Limits) -> Result<(SibFile, Reading), (ErrorCode, u64)> {
    let f = if sibap::compact::is_compact(bytes) { SibFile::read_compact(bytes, &limits) } else { SibFile::read(bytes, &limits) }.map_err(|e| key(&e))?;
    let r = Reading { header: f.header.clone(), skeleton: f.skeleton.clone(), frames: bits(&f.frames()) };
    Ok((f, r))
}

/// Target `differential`: the input is a SIB file, checked as it is and with its
/// CRCs repaired ([`with_fixed_crcs`]). The nom decoder and the binrw
/// model must give the same header, skeleton and frames bit for bit, or fail with
/// the same error code at the same offset. An accepted model must survive its
/// canonical writer: the rewritten bytes are valid and read back to the same model.
pub fn differential(data: &[u8]) {
    if sibap::compact::is_compact(data) {
        with_fixed_crcs(data, compact_differential_checks);
    } else {
        with_fixed_crcs(data, differential_checks);
    }
}

/// [`differential`] on a compact file (spec 14): `compact::decode`, which feeds the
/// expansion chunk by chunk to the streaming decoder, against the model's own
/// compact reader (`SibFile::read_compact`), which builds the expansion whole. Same
/// header and frames, or the same code at the same compact offset; an accepted model
/// rewritten as a compact file decodes to the same frames.
fn compact_differential_checks(data: &[u8]) {
    let limits = compare_limits();
    let output = sibap::compact::read_header(data, &limits).map_or(0, |h| 4 * h.frame_count as usize * h.source_dofs as usize);
    let fixed = alloc::PER_DOF * 65536 + sibap::predictive::RESIDUAL_CACHE_BYTES + alloc::CONSTANT;
    // The reference holds one chunk of the expansion (at most a segment and 23 bytes,
    // twice while the decoder buffers it); the model the whole expansion (21 bytes per
    // input byte) and its offset table (at most 40 bytes per input byte).
    let a = within("compact::decode", output + 8 * data.len() + fixed, || read_with_decoder(data, limits));
    let model_bound = 2 * output.min(limits.max_alloc_bytes as usize) + 64 * data.len() + fixed;
    let b = within("SibFile::read_compact", model_bound, || read_with_model(data, limits));
    match (&a, &b) {
        (Ok(a), Ok((model, b))) => {
            assert_eq!(a.header, b.header, "the readers see different headers");
            assert!(a.frames == b.frames, "the readers decode different frames");
            let rewritten = sibap::compact::write(model, sibap::compact::Streams::Keep).expect("an accepted model must be writable");
            assert!(read_with_decoder(&rewritten.bytes, limits).map(|r| r.frames) == Ok(a.frames.clone()), "the compact rewrite decodes to other frames");
        }
        (Err(ea), Err(eb)) => assert_eq!(ea, eb, "the readers reject with different codes or offsets"),
        (a, b) => panic!("one reader accepts, the other rejects: decoder {:?}, model {:?}", a.as_ref().map(|_| "accepted"), b.as_ref().map(|_| "accepted")),
    }
}

fn differential_checks(data: &[u8]) {
    let limits = compare_limits();
    let mem = MemoryBound::of(data, &limits);
    let opts = DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict);
    let a = within("the whole-buffer decode", mem.whole(), || sibap::decode(data, opts))
        .map(|d| Reading { header: d.header, skeleton: d.skeleton, frames: bits(&d.frames) })
        .map_err(|e| key(&e));
    // The model reader owns every value of the file (residuals, floats, indices: at
    // most one slot of 4 bytes per output value, twice for vector growth), charged to
    // `max_alloc_bytes` before allocation; its frames are the output.
    let model_bound = 2 * mem.output.min(limits.max_alloc_bytes as usize) + mem.streaming();
    let b = within("the model reader (SibFile::read)", model_bound, || SibFile::read(data, &limits)).map_err(|e| key(&e)).map(|f| {
        let frames = within("the model's frames (SibFile::frames)", mem.whole(), || f.frames());
        let r = Reading { header: f.header.clone(), skeleton: f.skeleton.clone(), frames: bits(&frames) };
        (f, r)
    });
    match (&a, &b) {
        (Ok(a), Ok((model, b))) => {
            assert_eq!(a.header, b.header, "the readers see different headers");
            assert_eq!(a.skeleton, b.skeleton, "the readers see different skeletons");
            assert!(a.frames == b.frames, "the readers decode different frames");
            let rewritten = model.write().expect("an accepted model must be writable");
            let again = SibFile::read(&rewritten, &limits).expect("the rewrite of an accepted model must be readable");
            assert_eq!(&again, model, "the canonical rewrite reads back to another model");
            assert!(via_decoder(&rewritten, limits) == Ok(a.frames.clone()), "the canonical rewrite decodes to other frames");
        }
        (Err(ea), Err(eb)) => assert_eq!(ea, eb, "the readers reject with different codes or offsets"),
        (a, b) => panic!("one reader accepts, the other rejects: decoder {:?}, model {:?}", a.as_ref().map(|_| "accepted"), b.as_ref().map(|_| "accepted")),
    }
}

// ---------------------------------------------------------------------------------
// structured

/// A mutation of the `structured` target.
fn mutate(u: &mut Unstructured<'_>, bytes: &mut Vec<u8>) -> arbitrary::Result<()> {
    let len = bytes.len();
    match u.int_in_range(0u8..=7)? {
        0 | 1 => {
            let i = u.choose_index(len)?;
            bytes[i] ^= 1 << u.int_in_range(0u8..=7)?;
        }
        2 | 3 => {
            let i = u.choose_index(len)?;
            bytes[i] = u.arbitrary()?;
        }
        4 => {
            // A little-endian u16/u32 overwrite: counts and lengths are multi-byte.
            let i = u.choose_index(len)?;
            let v: u32 = u.arbitrary()?;
            for (k, b) in v.to_le_bytes().iter().enumerate().take(if u.arbitrary()? { 2 } else { 4 }) {
                if let Some(slot) = bytes.get_mut(i + k) {
                    *slot = *b;
                }
            }
        }
        5 => {
            let i = u.int_in_range(0..=len)?;
            bytes.truncate(i);
        }
        6 => {
            let i = u.int_in_range(0..=len)?;
            let n = u.int_in_range(1..=16)?;
            let ins = u.bytes(n)?.to_vec();
            bytes.splice(i..i, ins);
        }
        _ => {
            let i = u.choose_index(len)?;
            let n = u.int_in_range(1..=16usize)?.min(len - i);
            bytes.drain(i..i + n);
        }
    }
    Ok(())
}

/// The first byte from which a `structured` input builds a hostile shape.
pub const HOSTILE_STRUCTURED: u8 = 0xE0;

/// The first of the eight first bytes (`0xD0..=0xD7`) from which a `structured` input
/// builds a hostile mode-3 shape ([`synth::arbitrary_hostile_prefix_file`]). Below
/// [`HOSTILE_STRUCTURED`], so the inputs that built mode-2 hostile shapes still do;
/// no committed seed began with these bytes when they were given this meaning.
pub const HOSTILE_PREFIX_STRUCTURED: u8 = 0xD0;

/// The memory bounds alone (no other property), for a file built to be hostile: the
/// whole-buffer decode, the streaming decoder, `validate` and `inspect`.
fn decode_memory_checks(data: &[u8], limits: Limits) {
    let mem = MemoryBound::of(data, &limits);
    let opts = DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict);
    let whole = within("the whole-buffer decode", mem.whole(), || sibap::decode(data, opts).map(|d| d.header.frame_count as u64).map_err(|e| key(&e)));
    let streamed = within("the streaming decode (4 KiB pieces)", mem.streaming(), || stream_count(data, opts));
    assert_eq!(whole, streamed, "decode() and the streaming decoder differ");
    let report = within("validate", mem.streaming(), || sibap::validator::validate_with(data, &limits));
    assert_eq!(report.valid, whole.is_ok(), "the validator and the decoder disagree on validity");
    let _ = within("inspect", mem.streaming(), || inspect(data));
}

/// Target `structured`: the input drives [`arbitrary_file`], which builds a valid
/// model. Its canonical bytes must be accepted by both readers, read back to the
/// same model, rewrite to the same bytes, and decode to the model's frames, fed
/// whole or in pieces. Then up to 6 fuzzer-chosen mutations (bit flips, byte and
/// word overwrites, truncation, insertion, deletion), optionally with the CRCs
/// repaired so the field checks see them, must not panic, and the readers must
/// agree on the mutated bytes ([`differential`], [`stream_split`]).
///
/// One time in four, before those mutations, one predictive segment's stream is
/// damaged by the letter of spec 5.4.4 (mode 3) or 5.3.5 (mode 2)
/// ([`gen::stream_fault`]: cut short, inside an escape's raw bits too, a padding bit
/// set, bytes after it, a run past the last row, a wrong length, a bit flipped); when
/// no other mutation follows and the spec decides the outcome, the decoder must
/// report exactly that error code at that offset.
///
/// An input whose first byte is `0xE0` or more (one in eight) builds a hostile shape
/// instead, from the bytes after it ([`synth::arbitrary_hostile_file`]: many rows ×
/// many columns in mode 2, model 0, all-zero streams, long escapes, deep skeletons up
/// to the joint limit), and one whose first byte is `0xD0` to `0xD7` (one in 32) the
/// mode-3 hostile shapes ([`synth::arbitrary_hostile_prefix_file`]: the same, with
/// runs of zeros of every length); every reader must then also keep to its memory
/// bound.
pub fn structured(data: &[u8]) {
    let first = data.first().copied().unwrap_or(0);
    let hostile = first >= HOSTILE_STRUCTURED;
    let hostile_prefix = (HOSTILE_PREFIX_STRUCTURED..HOSTILE_PREFIX_STRUCTURED + 8).contains(&first);
    let mut u = Unstructured::new(if hostile || hostile_prefix { &data[1..] } else { data });
    let model = if hostile {
        synth::arbitrary_hostile_file(&mut u)
    } else if hostile_prefix {
        synth::arbitrary_hostile_prefix_file(&mut u)
    } else {
        arbitrary_file(&mut u)
    };
    let Ok(model) = model else { return };
    let bytes = match model.write() {
        Ok(b) => b,
        Err(e) => panic!("synth built an invalid model: {e}"),
    };
    let limits = compare_limits();
    let back = SibFile::read(&bytes, &limits).expect("a synth model must be readable");
    assert_eq!(back, model, "read(write(model)) != model");
    assert_eq!(back.to_bytes_unchecked(), bytes, "write(read(bytes)) != bytes");
    let want = bits(&model.frames());
    assert!(via_decoder(&bytes, limits) == Ok(want.clone()), "the decoder's frames differ from the model's");
    let pieces: Vec<usize> = (0..u.int_in_range(1..=4).unwrap_or(1)).map(|_| u.int_in_range(1..=64).unwrap_or(1)).collect();
    assert!(via_stream(&bytes, &pieces, limits) == Ok(want), "streamed frames differ (pieces {pieces:?})");

    let mut mutated = bytes.clone();
    // A damaged stream first (the random mutations below rarely keep a stream's
    // length and CRC right, so they seldom reach the stream checks).
    let mut prescribed = None;
    if u.ratio(1, 4).unwrap_or(false) {
        if let Ok(Some(fault)) = gen::stream_fault(&mut u, &model, &bytes) {
            prescribed = fault.expected.map(|e| (e, fault.what));
            mutated = fault.bytes;
        }
    }
    let count = u.int_in_range(0..=6).unwrap_or(0);
    let faulted = mutated.clone();
    for _ in 0..count {
        if mutated.is_empty() || mutate(&mut u, &mut mutated).is_err() {
            break;
        }
    }
    if u.arbitrary().unwrap_or(false) {
        fix_crcs(&mut mutated);
    }
    if let Some((want, what)) = prescribed.filter(|_| mutated == faulted) {
        // Nothing but the stream fault: the spec says what the decoder reports.
        let got = via_decoder(&mutated, limits).map(|_| ());
        assert_eq!(got, Err(want), "the decoder's verdict on a stream fault is not the spec's ({what})");
    }
    if hostile || hostile_prefix {
        // The hostile model itself: every reader within its bound (spec 7.2).
        decode_memory_checks(&bytes, compare_limits());
    }
    if mutated == bytes {
        return;
    }
    differential_checks(&mutated);
    for recovery in [Recovery::Strict, Recovery::ResumeAtAnchor] {
        split_checks(&SplitPlan { recovery, sizes: vec![3, 1, 7], file: &mutated });
    }
}

// ---------------------------------------------------------------------------------
// encode

/// A small NaN-free value series of one DOF: constant, ramp, random walk, free
/// values, or with rare large, tiny and subnormal values.
fn arbitrary_series(u: &mut Unstructured<'_>, frames: usize) -> arbitrary::Result<Vec<f32>> {
    let small = |u: &mut Unstructured<'_>| -> arbitrary::Result<f32> { Ok(u.int_in_range(-4096i32..=4096)? as f32 / 64.0) };
    let mut v = Vec::with_capacity(frames);
    match u.int_in_range(0u8..=5)? {
        0 => v.resize(frames, small(u)?),
        1 => {
            let (a, d) = (small(u)?, small(u)? / 16.0);
            v.extend((0..frames).map(|i| a + d * i as f32));
        }
        2 | 3 => {
            let mut x = small(u)?;
            for _ in 0..frames {
                v.push(x);
                x += u.int_in_range(-64i32..=64).unwrap_or(0) as f32 / 256.0;
            }
        }
        4 => {
            for _ in 0..frames {
                v.push(small(u)?);
            }
        }
        _ => {
            for _ in 0..frames {
                v.push(match u.int_in_range(0u8..=7)? {
                    0 => f32::from_bits(u.int_in_range(1u32..=0x007F_FFFF)?),
                    1 => u.int_in_range(-20_000i32..=20_000)? as f32,
                    2 => -0.0,
                    3 => 1e-6 * u.int_in_range(-100i32..=100)? as f32,
                    _ => small(u)?,
                });
            }
        }
    }
    Ok(v)
}

/// An arbitrary small motion: no skeleton, MPEG-4 BAP ids, a BVH chain or an
/// Acclaim chain; 1-24 frames, 1-8 DOF columns (a skeleton may have none).
pub fn arbitrary_motion(u: &mut Unstructured<'_>) -> arbitrary::Result<sibap_motion::Motion> {
    use sibap_motion::{Channel, ChannelKind, Convention, EulerOrder, FrameRate, Joint, Motion};
    let frames = u.int_in_range(1usize..=24)?;
    let frame_rate = FrameRate::new(u.int_in_range(1..=240)?, if u.ratio(3, 4)? { 1 } else { u.int_in_range(1..=1001)? });
    let shape = u.int_in_range(0u8..=3)?;
    let (mut dof_names, mut bap_ids, mut skeleton) = (Vec::new(), None, None);
    match shape {
        0 => dof_names = (0..u.int_in_range(1usize..=8)?).map(|k| format!("dof{k}")).collect(),
        1 => {
            let mut ids: Vec<u16> = (0..u.int_in_range(1usize..=8)?).map(|_| u.int_in_range(1u16..=296).unwrap_or(1)).collect();
            ids.sort_unstable();
            ids.dedup();
            dof_names = ids.iter().map(|i| format!("bap{i}")).collect();
            bap_ids = Some(ids);
        }
        _ => {
            let convention = if shape == 2 { Convention::Bvh } else { Convention::Acclaim };
            let mut joints = Vec::new();
            let mut next = 0usize;
            for i in 0..u.int_in_range(1usize..=3)? {
                let mut channels = Vec::new();
                let kinds: &[ChannelKind] = if i == 0 { &ChannelKind::ALL } else { &ChannelKind::ALL[3..] };
                for &kind in kinds {
                    if u.ratio(1, 2)? {
                        channels.push(Channel { kind, dof: next });
                        dof_names.push(format!("j{i}.{}", kind.bvh_name()));
                        next += 1;
                    }
                }
                let len = u.int_in_range(1i32..=64)? as f32 / 8.0;
                joints.push(Joint {
                    name: format!("j{i}"),
                    parent: i.checked_sub(1),
                    offset: if i == 0 { [0.0; 3] } else { [0.0, -len, 0.0] },
                    axis: [0.0, 0.0, if convention == Convention::Acclaim { u.int_in_range(-90i32..=90)? as f32 } else { 0.0 }],
                    axis_order: *u.choose(&EulerOrder::ALL)?,
                    channels,
                    end_site: Some([0.0, -1.0, 0.0]),
                });
            }
            let cm_per_unit = if u.arbitrary()? { Some(2.54 / 0.45) } else { None };
            skeleton = Some(sibap_motion::Skeleton { convention, joints, cm_per_unit, degrees: true });
        }
    }
    let m = dof_names.len();
    let columns: Vec<Vec<f32>> = (0..m).map(|_| arbitrary_series(u, frames)).collect::<arbitrary::Result<_>>()?;
    let values = (0..frames * m).map(|i| columns[i % m][i / m]).collect();
    Ok(Motion { name: "fuzz".into(), frame_rate, dof_names, bap_ids, skeleton, values })
}

/// The first byte from which an `encode` input builds a deep skeleton.
pub const DEEP_ENCODE: u8 = 0xF8;

/// The joint count past which a default decoder rejects a `skel` chunk (spec 8).
pub const DEFAULT_MAX_JOINTS: usize = 1024;

/// A motion on a deep skeleton: one parent chain (BVH or Acclaim) of up to 1100
/// joints (log-uniform, often exactly 1024 or 1025: the default decoder's limit and
/// one past it), 1-4 frames and at most 8 DOF columns on the first joints (the
/// others have no channels); one time in eight a joint name of 256 bytes, one past
/// the `skel` chunk's limit.
pub fn arbitrary_deep_motion(u: &mut Unstructured<'_>) -> arbitrary::Result<sibap_motion::Motion> {
    use sibap_motion::{Channel, ChannelKind, Convention, EulerOrder, FrameRate, Joint, Motion, Skeleton};
    let frames = u.int_in_range(1usize..=4)?;
    let joints_n = match u.int_in_range(0u8..=3)? {
        0 => DEFAULT_MAX_JOINTS,
        1 => DEFAULT_MAX_JOINTS + 1,
        _ => u.int_in_range(1usize..=1100)?,
    };
    let convention = if u.arbitrary()? { Convention::Bvh } else { Convention::Acclaim };
    let long_name = if u.ratio(1, 8)? { Some(u.int_in_range(0..=joints_n - 1)?) } else { None };
    let mut dof_names = Vec::new();
    let mut joints = Vec::with_capacity(joints_n);
    for i in 0..joints_n {
        let mut channels = Vec::new();
        let kinds: &[ChannelKind] = if i == 0 { &ChannelKind::ALL } else { &ChannelKind::ALL[3..] };
        for &kind in kinds {
            if dof_names.len() < 8 && u.ratio(1, 2)? {
                channels.push(Channel { kind, dof: dof_names.len() });
                dof_names.push(format!("j{i}.{}", kind.bvh_name()));
            }
        }
        let name = if long_name == Some(i) { format!("j{i}{}", "x".repeat(256)) } else { format!("j{i}") };
        joints.push(Joint {
            name,
            parent: i.checked_sub(1),
            offset: if i == 0 { [0.0; 3] } else { [0.0, -(u.int_in_range(1i32..=16)? as f32) / 8.0, 0.0] },
            axis: [0.0, 0.0, if convention == Convention::Acclaim { u.int_in_range(-90i32..=90)? as f32 } else { 0.0 }],
            axis_order: *u.choose(&EulerOrder::ALL)?,
            channels,
            end_site: if i + 1 == joints_n { Some([0.0, -1.0, 0.0]) } else { None },
        });
    }
    if dof_names.is_empty() {
        // At least one column, on the root.
        joints[0].channels.push(Channel { kind: ChannelKind::ALL[3], dof: 0 });
        dof_names.push(format!("j0.{}", ChannelKind::ALL[3].bvh_name()));
    }
    let m = dof_names.len();
    let columns: Vec<Vec<f32>> = (0..m).map(|_| arbitrary_series(u, frames)).collect::<arbitrary::Result<_>>()?;
    let values = (0..frames * m).map(|i| columns[i % m][i / m]).collect();
    let skeleton = Some(Skeleton { convention, joints, cm_per_unit: Some(2.54 / 0.45), degrees: true });
    Ok(Motion { name: "fuzz-deep".into(), frame_rate: FrameRate::new(30, 1), dof_names, bap_ids: None, skeleton, values })
}

/// Arbitrary encoder options: fixed parameters or a search goal, and settings.
pub fn arbitrary_encode_options(u: &mut Unstructured<'_>, frames: usize, dofs: usize) -> arbitrary::Result<sibap_encoder::EncodeOptions> {
    use sibap_encoder::{EncodeOptions, Goal, LoopMode, SearchMode, Settings, Variant};
    let mut settings = if u.ratio(3, 4)? { Settings::improved() } else { Settings::paper() };
    if u.ratio(1, 4)? {
        settings.loop_mode = LoopMode::Open;
    }
    settings.variant = if u.ratio(3, 4)? { settings.variant } else { *u.choose(&[Variant::Improved, Variant::Paper])? };
    settings.bits = if u.ratio(2, 3)? { 8 } else { u.int_in_range(1..=16)? };
    if u.ratio(1, 4)? {
        settings.rqt = Some(*u.choose(&[1e-6, 1e-3, 0.01, 0.5])?);
    }
    settings.refits = u.int_in_range(0..=3)?;
    if u.ratio(1, 4)? {
        settings.anchor_every = Some(u.int_in_range(1..=4)?);
    }
    let k = *u.choose(&[0.0, 0.01, 0.1, 1.0, 10.0])?;
    let mut opts = match u.int_in_range(0u8..=4)? {
        0 | 1 => EncodeOptions::fixed(u.int_in_range(0..=dofs as u16 + 1)?, u.int_in_range(1..=frames as u16 + 1)?, k),
        2 => EncodeOptions::search(Goal::MinMerit { max_ratio: *u.choose(&[0.05, 0.3, 1.0, 4.0])? }),
        3 => EncodeOptions::search(Goal::MaxDefCm(*u.choose(&[0.0, 0.001, 0.1, 1.0, 25.0])?)),
        _ => EncodeOptions::search(Goal::MaxErrorCm(*u.choose(&[0.0, 0.001, 0.1, 1.0, 25.0])?)),
    };
    opts.settings = settings;
    if opts.goal.is_some() {
        if u.ratio(1, 3)? {
            opts.k = Some(k);
        }
        if u.ratio(1, 4)? {
            opts.fdf = Some(u.int_in_range(0..=dofs as u16)?);
        }
        if u.ratio(1, 4)? {
            opts.segment_frames = Some(u.int_in_range(1..=frames as u16)?);
        }
        // Exhaustive search is the reference the pruned one must match; small inputs only.
        if frames * dofs <= 48 && u.ratio(1, 4)? {
            opts.search = SearchMode::Exhaustive;
        }
    }
    Ok(opts)
}

/// Target `encode`: the input drives [`arbitrary_motion`] and
/// [`arbitrary_encode_options`]. The encoder must not panic and must not build an
/// invalid file (`EncodeError::Container`); input, option and infeasibility errors
/// are fine. An encoding must be self-consistent — its bytes are the canonical,
/// valid bytes of its model, of exactly the predicted size, and decode (reference
/// decoder) bit for bit to the frames it reports; the decoded motion is finite and
/// has the motion's shape — and keep its promise: a search goal is met (DEF or
/// largest error at most the bound in the goal's units, or the size within
/// `max_ratio` of the raw size), and the exhaustive search (run on small inputs
/// instead of the pruned one) finds a file of the same size as the pruned search.
///
/// An input whose first byte is `0xF8` or more ([`DEEP_ENCODE`]) builds a deep
/// skeleton instead, from the bytes after it ([`arbitrary_deep_motion`]): a joint
/// chain up to past the default decoder's 1024-joint limit, sometimes a name over
/// 255 bytes. The encoder must refuse what the default decoder would reject (never
/// an invalid file, never an internal error), and in every case its peak heap stays
/// within its own estimate ([`sibap_encoder::estimated_peak_bytes`], what its memory
/// budget is charged with) plus the optional speed-ups of a search
/// ([`sibap_encoder::search_speedup_bytes`], taken only within the budget).
pub fn encode(data: &[u8]) {
    use sibap_encoder::{EncodeError, Goal, SearchMode};
    let deep = data.first().is_some_and(|&b| b >= DEEP_ENCODE);
    let mut u = Unstructured::new(if deep { &data[1..] } else { data });
    let motion = if deep { arbitrary_deep_motion(&mut u) } else { arbitrary_motion(&mut u) };
    let Ok(motion) = motion else { return };
    let (frames, dofs) = (motion.frame_count(), motion.dof_count());
    let Ok(opts) = arbitrary_encode_options(&mut u, frames.max(1), dofs) else { return };
    // The bytes after the v1 options choose the SIB 1.1 predictive encoder's options
    // (after, so that older inputs still drive the v1 encoder exactly as they did).
    if let Ok(p) = arbitrary_predictive_options(&mut u, frames.max(1)) {
        encode_predictive_checks(&motion, &p);
    }
    // The estimate the budget is charged with, plus the speed-ups a search takes only
    // within what the budget leaves.
    let estimate = sibap_encoder::estimated_peak_bytes(&motion, &opts).saturating_add(sibap_encoder::search_speedup_bytes(&motion, &opts));
    let out = within("the encoder (its estimated_peak_bytes and search_speedup_bytes)", estimate.min(usize::MAX as u64) as usize, || {
        sibap_encoder::encode(&motion, &opts)
    });
    let out = match out {
        Ok(out) => out,
        Err(EncodeError::Container(e)) => panic!("the encoder built an invalid file: {e}"),
        Err(EncodeError::Input(e)) if e.contains("internal error") => panic!("{e}"),
        Err(_) => return,
    };
    let what = format!("{opts:?}");
    assert_eq!(out.file.write().as_deref().map_err(|e| e.to_string()), Ok(&out.bytes[..]), "{what}: bytes are not the model's canonical bytes");
    assert_eq!(out.bytes.len() as u64, sibap_encoder::predicted_size(&out.file), "{what}: size differs from the prediction");
    let d = sibap::decode(&out.bytes, DecoderOptions::default()).unwrap_or_else(|e| panic!("{what}: the encoding does not decode: {e}"));
    assert!(bits(&d.frames) == bits(&out.decoded), "{what}: the decoder's frames differ from the encoder's reconstruction");
    assert_eq!(d.header.frame_count as usize, frames, "{what}: frame count");
    assert_eq!(d.header.frame_rate, sibap_encoder::bridge::frame_rate_to_file(motion.frame_rate), "{what}: frame rate");
    assert_eq!(out.decoded_motion.len(), frames * dofs, "{what}: decoded motion shape");
    assert!(out.decoded_motion.iter().all(|v| v.is_finite()), "{what}: a decoded value is not finite");
    assert!((out.params.fdf as usize) <= d.header.coded_dofs(), "{what}: F over the coded DOFs");
    if let Some(s) = &out.stats.search {
        assert_eq!(s.size, out.bytes.len() as u64, "{what}: the search's size is not the file's");
    }
    // The goal's promise, in the goal's units (cm when the skeleton's scale is known).
    let r = &out.report;
    let tol = |x: f64| x + 1e-9 * x.abs().max(1.0);
    match opts.goal {
        Some(Goal::MaxDefCm(x)) => {
            let def = r.def_cm.unwrap_or(r.def);
            assert!(def <= tol(x), "{what}: DEF {def} over the goal {x}");
        }
        Some(Goal::MaxErrorCm(x)) => {
            let e = r.max_error_cm.unwrap_or(r.max_error);
            assert!(e <= tol(x), "{what}: largest error {e} over the goal {x}");
        }
        Some(Goal::MinMerit { max_ratio }) => {
            assert!(out.bytes.len() as f64 <= max_ratio * out.stats.raw_bytes as f64, "{what}: size over max_ratio * raw");
        }
        None => {}
    }
    if opts.search == SearchMode::Exhaustive && opts.goal.is_some() {
        let pruned = sibap_encoder::encode(&motion, &sibap_encoder::EncodeOptions { search: SearchMode::Pruned, ..opts.clone() })
            .unwrap_or_else(|e| panic!("{what}: the pruned search fails where the exhaustive one succeeds: {e}"));
        assert_eq!(pruned.bytes.len(), out.bytes.len(), "{what}: pruned and exhaustive searches find different sizes");
    }
}

/// Arbitrary options of the predictive encoder (SIB 1.1 mode 2, or one time in three
/// SIB 1.4 mode 3).
pub fn arbitrary_predictive_options(u: &mut Unstructured<'_>, frames: usize) -> arbitrary::Result<sibap_encoder::predictive::PredictiveOptions> {
    use sibap_encoder::Goal;
    let goal = match u.int_in_range(0u8..=3)? {
        0 => None,
        1 => Some(Goal::MaxDefCm(*u.choose(&[0.0, 0.001, 0.1, 1.0, 25.0])?)),
        2 => Some(Goal::MaxErrorCm(*u.choose(&[0.0, 0.001, 0.1, 1.0, 25.0])?)),
        _ => Some(Goal::MinMerit { max_ratio: 1.0 }),
    };
    let global_step = if u.ratio(1, 5)? { Some(*u.choose(&[1e-6, 0.01, 1.0, 100.0])?) } else { None };
    let segment_frames = if u.ratio(1, 2)? { sibap_encoder::predictive::DEFAULT_SEGMENT_FRAMES } else { u.int_in_range(1..=frames as u16 + 1)? };
    let anchor_every = if u.ratio(1, 4)? { Some(u.int_in_range(1..=4)?) } else { None };
    // Drawn last, so that an older input still gives the options it gave; one that has
    // run out draws 0, mode 2, as before.
    let coder = if u.int_in_range(0u8..=2).unwrap_or(0) == 2 { sibap::predictive::ResidualCoder::Prefix } else { sibap::predictive::ResidualCoder::Rans };
    Ok(sibap_encoder::predictive::PredictiveOptions { goal, global_step, segment_frames, anchor_every, coder, ..Default::default() })
}

/// The predictive encoder on one motion: it must not panic or build an invalid file;
/// a file it returns is canonical, of its predicted size, declares 1.1 (1.2 with a
/// masked initial pose, 1.3 with sorted columns, 1.4 with mode-3 segments, each coded
/// as the options say), decodes bit
/// for bit to the encoder's reconstruction (whole and in 7-byte pieces) and meets the
/// error bound it was given, with a peak heap within its own estimate. Option, input
/// and infeasibility errors are fine (a motion past the default decoder limits is
/// refused with an input error).
pub fn encode_predictive_checks(motion: &sibap_motion::Motion, p: &sibap_encoder::predictive::PredictiveOptions) {
    use sibap_encoder::{EncodeError, Goal};
    let estimate = sibap_encoder::predictive::estimated_peak_bytes(motion);
    let out = within("the predictive encoder (its estimated_peak_bytes)", estimate.min(usize::MAX as u64) as usize, || {
        sibap_encoder::predictive::encode_predictive(motion, p)
    });
    let out = match out {
        Ok(out) => out,
        Err(EncodeError::Container(e)) => panic!("the predictive encoder built an invalid file: {e}"),
        Err(EncodeError::Input(e)) if e.contains("internal error") => panic!("{e}"),
        Err(_) => return,
    };
    let what = format!("{p:?}");
    assert_eq!(out.file.write().as_deref().map_err(|e| e.to_string()), Ok(&out.bytes[..]), "{what}: bytes are not the model's canonical bytes");
    assert_eq!(out.bytes.len() as u64, sibap_encoder::predicted_size(&out.file), "{what}: size differs from the prediction");
    // Mode 2 says 1.1; the compact layouts (used exactly when they save
    // MIN_LAYOUT_SAVING bytes together) 1.2 (masked pose) or 1.3 (sorted columns);
    // mode 3 1.4 ([ENC-3]), whatever the layout. Every segment has the coder asked for.
    let h = &out.file.header;
    let layout = sibap_encoder::predictive_head_layout(h.source_dofs as usize, &h.initial_pose, h.coded_dofs());
    assert_eq!((h.pose_masked, h.columns_sorted), (layout.pose_masked, layout.columns_sorted), "{what}: the layout is the one that saves enough");
    assert!(!h.columns_sorted || h.column_order_is_sorted(), "{what}: sorted columns with an order that is not increasing");
    assert!(out.file.segments.iter().all(|s| s.mode() == p.coder.mode()), "{what}: a segment is not coded as asked");
    if p.coder == sibap::predictive::ResidualCoder::Prefix {
        // (A one-frame file has no segment; the encoder says 1.4 for it too, as mode 2
        // says 1.1 for it: not checked, as below.)
        if !out.file.segments.is_empty() {
            assert_eq!(h.version_minor, sibap::format::VERSION_MINOR_PREFIX, "{what}: a file with mode-3 segments says 1.4");
        }
    } else if h.columns_sorted {
        assert_eq!(h.version_minor, 3, "{what}: a file with sorted columns says 1.3");
    } else if h.pose_masked {
        assert_eq!(h.version_minor, 2, "{what}: a file with a masked initial pose says 1.2");
    } else if !out.file.segments.is_empty() {
        assert_eq!(h.version_minor, 1, "{what}: a file with mode-2 segments says 1.1");
    }
    let d = sibap::decode(&out.bytes, DecoderOptions::default()).unwrap_or_else(|e| panic!("{what}: the encoding does not decode: {e}"));
    assert!(bits(&d.frames) == bits(&out.decoded), "{what}: the decoder's frames differ from the encoder's reconstruction");
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    let mut streamed = Vec::new();
    for piece in out.bytes.chunks(7) {
        dec.feed(piece, &mut |ev| {
            if let Event::Frame { values, .. } = ev {
                streamed.extend_from_slice(values)
            }
        })
        .unwrap_or_else(|e| panic!("{what}: streaming decode fails: {e}"));
    }
    dec.finish().unwrap_or_else(|e| panic!("{what}: streaming decode fails: {e}"));
    assert!(bits(&streamed) == bits(&out.decoded), "{what}: streaming and whole-file decoding differ");
    assert!(out.decoded_motion.iter().all(|v| v.is_finite()), "{what}: a decoded value is not finite");
    let r = &out.report;
    let tol = |x: f64| x + 1e-9 * x.abs().max(1.0);
    if p.global_step.is_none() {
        match p.goal.unwrap_or(Goal::MaxDefCm(sibap_encoder::predictive::DEFAULT_DEF_CM)) {
            Goal::MaxDefCm(x) => assert!(r.def_cm.unwrap_or(r.def) <= tol(x), "{what}: DEF {} over {x}", r.def_cm.unwrap_or(r.def)),
            Goal::MaxErrorCm(x) => {
                assert!(r.max_error_cm.unwrap_or(r.max_error) <= tol(x), "{what}: largest error {} over {x}", r.max_error_cm.unwrap_or(r.max_error))
            }
            Goal::MinMerit { .. } => panic!("{what}: MinMerit must be refused"),
        }
    }
}

// ---------------------------------------------------------------------------------
// motion_text

/// The reader a `motion_text` input goes to (its first byte, modulo 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TextKind {
    /// `.asf` alone.
    Asf = 0,
    /// `.amc` against [`BUILTIN_ASF`].
    AmcBuiltinSkeleton = 1,
    /// An `.asf`, a NUL byte, then an `.amc` read against that skeleton.
    AsfThenAmc = 2,
    Bvh = 3,
    Bap = 4,
}

impl TextKind {
    pub const ALL: [TextKind; 5] = [TextKind::Asf, TextKind::AmcBuiltinSkeleton, TextKind::AsfThenAmc, TextKind::Bvh, TextKind::Bap];

    /// The input that sends `text` to this reader (used to build seeds).
    pub fn input(self, text: &[u8]) -> Vec<u8> {
        let mut v = vec![self as u8];
        v.extend_from_slice(text);
        v
    }
}

/// The skeleton that `.amc` inputs of kind [`TextKind::AmcBuiltinSkeleton`] are
/// read against: a root with all six DOFs and a three-bone chain, with CMU bone
/// names so that real AMC lines of those bones parse.
pub const BUILTIN_ASF: &str = "\
:version 1.10
:name fuzz
:units
  mass 1.0
  length 0.45
  angle deg
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name lhipjoint
    direction 0.6 -0.7 0.3
    length 2.4
    axis 0 0 0  XYZ
  end
  begin
    id 2
    name lfemur
    direction 0.34 -0.94 0
    length 7.2
    axis 0 0 20  XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
    id 3
    name ltibia
    direction 0.34 -0.94 0
    length 7.5
    axis 0 0 20  XYZ
    dof rx
    limits (-10.0 170.0)
  end
:hierarchy
  begin
    root lhipjoint
    lhipjoint lfemur
    lfemur ltibia
  end
";

fn builtin_asf() -> &'static sibap_motion::asf::Asf {
    static ASF: std::sync::OnceLock<sibap_motion::asf::Asf> = std::sync::OnceLock::new();
    ASF.get_or_init(|| sibap_motion::asf::parse(BUILTIN_ASF, "builtin.asf").expect("the built-in ASF parses"))
}

/// A skeleton is well formed: parents come first, channel columns are below
/// `columns` and no column is used twice.
fn check_skeleton(s: &sibap_motion::Skeleton, columns: Option<usize>) -> usize {
    let mut used = std::collections::HashSet::new();
    for (i, j) in s.joints.iter().enumerate() {
        assert!(j.parent.map_or(i == 0, |p| p < i), "joint {i} ({:?}) has parent {:?}; parents must come first", j.name, j.parent);
        assert!(j.offset.iter().chain(&j.axis).all(|v| v.is_finite()), "joint {i} has a non-finite offset or axis");
        assert!(j.end_site.is_none_or(|e| e.iter().all(|v| v.is_finite())), "joint {i} has a non-finite end site");
        for c in &j.channels {
            assert!(used.insert(c.dof), "column {} is used by two channels", c.dof);
            if let Some(m) = columns {
                assert!(c.dof < m, "channel column {} is not below the {m} columns", c.dof);
            }
        }
    }
    assert!(s.cm_per_unit.is_none_or(|c| c.is_finite() && c > 0.0), "cm_per_unit {:?}", s.cm_per_unit);
    used.len()
}

/// A motion that a reader accepted is well formed.
fn check_motion(m: &sibap_motion::Motion, what: &str) {
    let cols = m.dof_count();
    if cols == 0 {
        assert!(m.values.is_empty(), "{what}: values without columns");
    } else {
        assert_eq!(m.values.len() % cols, 0, "{what}: values are not whole frames");
    }
    assert!(m.values.iter().all(|v| v.is_finite()), "{what}: a non-finite value was accepted");
    assert!(m.frame_rate.num >= 1 && m.frame_rate.den >= 1, "{what}: frame rate {:?}", m.frame_rate);
    if let Some(ids) = &m.bap_ids {
        assert_eq!(ids.len(), cols, "{what}: one BAP id per column");
        assert!(ids.windows(2).all(|w| w[0] < w[1]), "{what}: BAP ids must ascend");
        assert!(ids.iter().all(|&i| (1..=sibap_motion::bap::MAX_BAP_ID).contains(&i)), "{what}: BAP id out of range");
    }
    if let Some(s) = &m.skeleton {
        let channels = check_skeleton(s, Some(cols));
        assert_eq!(channels, cols, "{what}: every column must be a channel of the skeleton");
    }
}

/// Same motion up to its name (which follows the file name): the promise of the
/// writers, read -> write -> read is exact.
fn assert_same_motion(a: &sibap_motion::Motion, b: &sibap_motion::Motion, what: &str) {
    assert_eq!(a.frame_rate, b.frame_rate, "{what}: the round trip changes the frame rate");
    assert_eq!(a.dof_names, b.dof_names, "{what}: the round trip changes the DOF names");
    assert_eq!(a.bap_ids, b.bap_ids, "{what}: the round trip changes the BAP ids");
    assert_eq!(a.skeleton, b.skeleton, "{what}: the round trip changes the skeleton");
    assert_eq!(a.values.len(), b.values.len(), "{what}: the round trip changes the frame count");
    assert!(bits(&a.values) == bits(&b.values), "{what}: the round trip changes values");
}

fn amc_checks(text: &str, asf: &sibap_motion::asf::Asf) {
    use sibap_motion::amc;
    let Ok(m) = amc::parse(text, "fuzz.amc", asf, amc::DEFAULT_FRAME_RATE) else { return };
    check_motion(&m, "AMC");
    assert!(m.skeleton.is_some(), "AMC: a motion without its skeleton");
    if let Ok(out) = amc::write(&m) {
        let back = amc::parse(&out, "round-trip.amc", asf, amc::DEFAULT_FRAME_RATE).unwrap_or_else(|e| panic!("AMC: the writer's output does not parse: {e}"));
        assert_same_motion(&m, &back, "AMC");
    }
}

/// Target `motion_text`: byte 0 (modulo 5) picks the reader ([`TextKind`]), the rest
/// is the text (invalid UTF-8 replaced, as the CLI's readers do). No reader may
/// panic; an accepted file gives a well-formed motion (whole frames of finite
/// values; BAP ids ascending in range; a skeleton whose channels are exactly the
/// columns, parents first) that its writer writes and the reader reads back to the
/// same motion. ASF: the skeleton survives `asf::write` (same shape).
pub fn motion_text(data: &[u8]) {
    use sibap_motion::{asf, bap, bvh};
    let Some((&k, rest)) = data.split_first() else { return };
    let kind = TextKind::ALL[k as usize % TextKind::ALL.len()];
    match kind {
        TextKind::Asf => {
            let text = String::from_utf8_lossy(rest);
            let Ok(a) = asf::parse(&text, "fuzz.asf") else { return };
            check_skeleton(&a.skeleton, None);
            if let Ok(out) = asf::write(&a.skeleton, &a.name) {
                let back = asf::parse(&out, "round-trip.asf").unwrap_or_else(|e| panic!("ASF: the writer's output does not parse: {e}"));
                assert!(asf::same_shape(&a.skeleton, &back.skeleton), "ASF: the round trip changes the skeleton");
            }
        }
        TextKind::AmcBuiltinSkeleton => amc_checks(&String::from_utf8_lossy(rest), builtin_asf()),
        TextKind::AsfThenAmc => {
            let split = rest.iter().position(|&b| b == 0).unwrap_or(rest.len());
            let (asf_text, amc_text) = (String::from_utf8_lossy(&rest[..split]), String::from_utf8_lossy(rest.get(split + 1..).unwrap_or(&[])));
            if let Ok(a) = asf::parse(&asf_text, "fuzz.asf") {
                check_skeleton(&a.skeleton, None);
                amc_checks(&amc_text, &a);
            }
        }
        TextKind::Bvh => {
            let Ok(m) = bvh::parse(&String::from_utf8_lossy(rest), "fuzz.bvh") else { return };
            check_motion(&m, "BVH");
            if let Ok(out) = bvh::write(&m) {
                let back = bvh::parse(&out, "round-trip.bvh").unwrap_or_else(|e| panic!("BVH: the writer's output does not parse: {e}"));
                assert_same_motion(&m, &back, "BVH");
            }
        }
        TextKind::Bap => {
            let Ok(m) = bap::parse(&String::from_utf8_lossy(rest), "fuzz.bap") else { return };
            check_motion(&m, "BAP");
            assert!(m.bap_ids.is_some(), "BAP: a motion without BAP ids");
            if let Ok(out) = bap::write(&m) {
                let back = bap::parse(&out, "round-trip.bap").unwrap_or_else(|e| panic!("BAP: the writer's output does not parse: {e}"));
                assert_same_motion(&m, &back, "BAP");
            }
        }
    }
}

// ---------------------------------------------------------------------------------
// Hostile seeds (issue 16)

/// A valid SIB 1.1 model of `segments` predictive segments of `nd` rows, `dofs`
/// coded source DOFs (the first `fdf` float columns, zero differences), every
/// predicted column on `model` with the slope predictor (the most work per value),
/// residuals from `residual(row, column)` (0 for model 0), optionally anchored.
pub fn mode2_model(dofs: u16, fdf: u16, nd: u16, segments: u32, model: u8, anchored: bool, residual: impl Fn(usize, usize) -> i32) -> SibFile {
    predictive_model(sibap::predictive::ResidualCoder::Rans, dofs, fdf, nd, segments, model, anchored, residual)
}

/// [`mode2_model`] with its residuals coded by `coder`: mode 2 (SIB 1.1) or mode 3
/// (SIB 1.4, `version_minor` 4 as [ENC-3] asks).
#[allow(clippy::too_many_arguments)]
pub fn predictive_model(
    coder: sibap::predictive::ResidualCoder,
    dofs: u16,
    fdf: u16,
    nd: u16,
    segments: u32,
    model: u8,
    anchored: bool,
    residual: impl Fn(usize, usize) -> i32,
) -> SibFile {
    use sibap::format::Profile;
    use sibap::predictive::{ColumnCoding, Predictor, ResidualCoder};
    let (m, f) = (dofs as usize, fdf as usize);
    let header = FileHeader {
        version_minor: if coder == ResidualCoder::Prefix { sibap::format::VERSION_MINOR_PREFIX } else { 1 },
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: sibap::FrameRate::new(30, 1),
        frame_count: 1 + segments * nd as u32,
        source_dofs: dofs,
        fdf,
        segment_frames: nd,
        column_order: (0..dofs).collect(),
        initial_pose: (0..m).map(|k| k as f32 * 0.25).collect(),
    };
    let columns: Vec<ColumnCoding> = (f..m).map(|_| ColumnCoding { step_code: 128, predictor: Predictor::Slope, model }).collect();
    let rows = nd as usize;
    let residuals: Vec<i32> = (0..rows * (m - f)).map(|i| if model == 0 { 0 } else { residual(i / (m - f), i % (m - f)) }).collect();
    let segments = (0..segments)
        .map(|s| sibap::Segment {
            first_frame: 1 + s * nd as u32,
            rows: nd,
            anchor: anchored.then(|| (0..m).map(|k| k as f32 * 0.5).collect()),
            table: Vec::new(),
            body: sibap::SegmentBody::Predictive { columns: columns.clone(), floats: vec![0.0; rows * f], residuals: residuals.clone(), coder },
        })
        .collect();
    SibFile { header, skeleton: None, segments, ancillary: Vec::new() }
}

/// A skeleton of `joints` joints in one parent chain (depth = joint count), one
/// rotation channel on each of the first `source_dofs` joints.
pub fn chain_skeleton(joints: usize, source_dofs: usize) -> (Skeleton, Vec<u8>) {
    use sibap::skel::{Channel, ChannelKind, Convention, EulerOrder, Joint};
    let joints: Vec<Joint> = (0..joints)
        .map(|i| Joint {
            name: format!("j{i}"),
            parent: i.checked_sub(1),
            offset: [0.0, 1.0, 0.0],
            axis: [0.0; 3],
            axis_order: EulerOrder::ALL[0],
            channels: if i < source_dofs { vec![Channel { kind: ChannelKind::ALL[3 + i % 3], dof: i }] } else { Vec::new() },
            end_site: (i + 1 == joints).then_some([0.0, 1.0, 0.0]),
        })
        .collect();
    let levels = (0..joints.len()).map(|i| (i as u8).min(4) + 1).collect();
    (Skeleton { convention: Convention::Bvh, joints, cm_per_unit: Some(2.54), degrees: true }, levels)
}

/// The hostile seeds of the file targets, by name: mode-2 worst shapes (a tiny file
/// declaring a huge matrix on model 0, of 16 MiB and within the
/// comparing targets' 4 MiB; an all-zero stream; the longest escapes; many segments)
/// and deep skeletons (one chain at the small joint limit of 300, one past it, one at
/// the default limit of 1024), then the mode-3 worst shapes ([`prefix_hostile_files`]).
/// Each at most 64 KiB (`-max_len` of `fuzz/ci.sh`).
pub fn hostile_files() -> Vec<(String, Vec<u8>)> {
    let mut out = mode2_hostile_files();
    out.extend(prefix_hostile_files());
    out
}

/// The mode-3 (SIB 1.4) hostile seeds, by name (`hostile-m3-*`): 4 MiB of model-0
/// output (no stream at all); a stream of zeros only, a run-of-16 symbol per 16
/// residuals of 63 columns × 8191 rows (and a run cut at the last row); every
/// residual the longest escape (a code and 23 raw bits); runs of 15 zeros
/// (8 + 4 + 2 + 1) between values ±1; and 64 short segments. The all-zero and the runs-of-15
/// streams hold more than the decoders' 1 MiB residual cache
/// (`sibap::predictive::RESIDUAL_CACHE_BYTES`), so runs straddle its end and the rows
/// after it are decoded again from the positions the checking pass left. Each at
/// most 64 KiB, and within the comparing targets' 4 MiB of output.
pub fn prefix_hostile_files() -> Vec<(String, Vec<u8>)> {
    use sibap::predictive::{ResidualCoder::Prefix, MAX_ABS_RESIDUAL};
    let esc = MAX_ABS_RESIDUAL as i32;
    let files: Vec<(&str, SibFile)> = vec![
        ("hostile-m3-model0-4mib", predictive_model(Prefix, 256, 0, 4095, 1, 0, true, |_, _| 0)),
        // Model 16 (P(0) = 0.998): the cheapest code of a run of 16. 63 × 8191 × 4
        // bytes of residuals: the cache ends at row 4161, inside a run of 16.
        ("hostile-m3-zero-stream", predictive_model(Prefix, 64, 1, 8191, 1, 16, true, |_, _| 0)),
        ("hostile-m3-long-escapes", predictive_model(Prefix, 8, 0, 256, 2, 1, false, move |t, j| if (t + j) % 2 == 0 { esc } else { -esc })),
        // A value every 16 rows, shifted by the column: runs of 15 = 8 + 4 + 2 + 1,
        // ending at every row offset (and at the last row); 40 × 8191 × 4 bytes of
        // residuals, the cache ends at row 6553, inside the runs of most columns.
        ("hostile-m3-runs-of-15", predictive_model(Prefix, 40, 0, 8191, 1, 60, false, |t, j| if (t + j) % 16 == 0 { 1 } else { 0 })),
        ("hostile-m3-many-segments", predictive_model(Prefix, 64, 0, 64, 64, 16, false, |t, j| if (t * 7 + j) % 97 == 0 { -2 } else { 0 })),
    ];
    files
        .into_iter()
        .map(|(name, f)| {
            let bytes = f.write().unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(bytes.len() <= 65536, "{name}: {} bytes, over -max_len", bytes.len());
            (name.to_string(), bytes)
        })
        .collect()
}

/// The mode-2 and deep-skeleton seeds of [`hostile_files`].
fn mode2_hostile_files() -> Vec<(String, Vec<u8>)> {
    use sibap::predictive::MAX_ABS_RESIDUAL;
    let esc = MAX_ABS_RESIDUAL as i32;
    let mut out: Vec<(String, SibFile)> = vec![
        // 16 384 frames × 256 DOFs = 16 MiB of output from about 2.4 kB. (The same
        // shape at `Limits::small()`'s 64 MiB made one `decode` execution take over
        // the 10 s timeout under AddressSanitizer on a loaded machine: four full
        // passes, fuzz/README.md.)
        ("hostile-m2-model0-16mib".into(), mode2_model(256, 0, 16383, 1, 0, false, |_, _| 0)),
        // 4 096 × 256 = 4 MiB: the largest the comparing targets decode.
        ("hostile-m2-model0-4mib".into(), mode2_model(256, 0, 4095, 1, 0, true, |_, _| 0)),
        // Model 16 (P(0) = 0.998): the rANS decoder runs for each of 4095 × 63 zeros.
        ("hostile-m2-zero-stream".into(), mode2_model(64, 1, 4095, 1, 16, true, |_, _| 0)),
        // Every residual the longest escape (E = 23), signs alternating.
        ("hostile-m2-long-escapes".into(), mode2_model(8, 0, 256, 2, 1, false, move |t, j| if (t + j) % 2 == 0 { esc } else { -esc })),
        // 64 segments of 64 rows × 64 model-0 columns.
        ("hostile-m2-many-segments".into(), mode2_model(64, 0, 64, 64, 0, false, |_, _| 0)),
    ];
    for (joints, name) in [(300, "hostile-skel-chain-300"), (301, "hostile-skel-chain-301"), (1024, "hostile-skel-chain-1024")] {
        let mut f = mode2_model(6, 1, 4, 2, 5, false, |t, j| (t as i32 - j as i32) % 3);
        f.skeleton = Some(chain_skeleton(joints, 6));
        out.push((name.into(), f));
    }
    out.into_iter()
        .map(|(name, f)| {
            let bytes = f.write().unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(bytes.len() <= 65536, "{name}: {} bytes, over -max_len", bytes.len());
            (name, bytes)
        })
        .collect()
}

/// A BVH whose joints nest `depth` deep (one chain), a rotation channel each, two frames.
pub fn deep_bvh(depth: usize) -> String {
    let mut t = String::from("HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n");
    for i in 1..depth {
        t += &format!("JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n");
    }
    t += "End Site\n{\nOFFSET 0 1 0\n}\n";
    t += &"}\n".repeat(depth);
    let row = |v: &str| [vec!["0"; 3], vec![v; depth - 1]].concat().join(" ");
    t += &format!("MOTION\nFrames: 2\nFrame Time: 0.0333333\n{}\n{}\n", row("0"), row("1"));
    t
}

/// An ASF whose `bones` bones form one chain from the root (`b1` .. `bN`), with an
/// `rz` DOF each when `dofs`.
pub fn chain_asf(bones: usize, dofs: bool) -> String {
    let mut t = String::from(
        ":version 1.10\n:name chain\n:units\n  mass 1.0\n  length 1\n  angle deg\n:root\n  order TX TY TZ RX RY RZ\n  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n:bonedata\n",
    );
    for i in 1..=bones {
        t += &format!("begin\nid {i}\nname b{i}\ndirection 0 1 0\nlength 1\naxis 0 0 0 XYZ\n{}end\n", if dofs { "dof rz\n" } else { "" });
    }
    t += ":hierarchy\nbegin\nroot b1\n";
    for i in 1..bones {
        t += &format!("b{i} b{}\n", i + 1);
    }
    t += "end\n";
    t
}

/// The deep-skeleton seeds of `motion_text`, by name, each under the 64 KiB of
/// `-max_len`: BVH nesting 1000 joints deep, an ASF chain of 700 bones, and an ASF
/// chain of 300 bones with a DOF each followed by two AMC frames.
pub fn deep_motion_texts() -> Vec<(String, Vec<u8>)> {
    let amc: String = (1..=2).map(|f| format!("{f}\nroot 0 0 0 0 0 0\n{}", (1..=300).map(|i| format!("b{i} {f}\n")).collect::<String>())).collect();
    let v = vec![
        ("deep-1000.bvh".to_string(), TextKind::Bvh.input(deep_bvh(1000).as_bytes())),
        ("chain-700.asf".to_string(), TextKind::Asf.input(chain_asf(700, false).as_bytes())),
        (
            "chain-300.asf-amc".to_string(),
            TextKind::AsfThenAmc.input(&[chain_asf(300, true).as_bytes(), b"\0", b":FULLY-SPECIFIED\n:DEGREES\n", amc.as_bytes()].concat()),
        ),
    ];
    for (name, t) in &v {
        assert!(t.len() <= 65536, "{name}: {} bytes, over -max_len", t.len());
    }
    v
}
