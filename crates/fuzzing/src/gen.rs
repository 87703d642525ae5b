//! Structure-aware generation of valid and near-valid SIB files with the reference
//! decoder's expected outcome: the engine of `sibap conformance fuzz`, usable from a
//! third party's own fuzz target.
//!
//! A [`Case`] is a file and what the reference decoder says about it
//! ([`Expected`]): the exact output bytes (raw little-endian `f32`, spec 7.1) or the
//! error code and offset (spec 9), plus a one-line description of how it was built.
//! Cases come from
//!
//! - valid models of every coding mode (dense, sparse, predictive in mode 2 and in
//!   mode 3), with and without `skel`, anchors and ancillary chunks
//!   ([`crate::synth::arbitrary_file`]);
//! - predictive files (mostly mode 3: runs of zeros, escapes, model-0 columns) whose
//!   stream is damaged by the letter of spec 5.3.5 and 5.4.4 ([`stream_fault`]): cut
//!   short (also inside an escape's raw bits), a padding bit set, bytes after the
//!   stream, a run past the column's last row, a stream of the wrong length, a bit
//!   flipped;
//! - seed files: [`crate::golden_files`] and any files you add (the CLI adds the
//!   conformance vectors);
//! - limit edges of spec 8 and 4: `M`, `n`, `4·n·M`, chunk `length` and `skel` `J`
//!   exactly at and one past the default limits, `M = 296` / `297` in profile 1,
//!   `index_bits` 16 / 17 / 0, `table_len = 2^b` / `2^b + 1`;
//!
//! then mutated (none, or one to three of): field-level overwrites with interesting
//! values at the fields of `HEAD`, `SEGM` and `skel` with the CRCs repaired
//! ([`crate::fix_crcs`]) so the damage reaches the field checks, non-finite and
//! subnormal `f32`s, bit flips without CRC repair, truncations, chunk removal,
//! duplication, swaps and insertions (unknown ancillary and critical chunks, bad
//! types, a second `HEAD`, a non-empty `DONE`), trailing data, payload bytes
//! inserted or removed with the `length` re-framed, chunk-type case flips and
//! signature damage.
//!
//! [`Generator::case`] is a pure function of the seed and the case index, so a run
//! is reproducible; [`Case::arbitrary`] builds a case from fuzzer-supplied bytes
//! instead. [`compare`] judges another decoder's [`Outcome`] against the expected
//! one, and [`shrink`] reduces a file while a predicate (typically "the decoders
//! still disagree in the same way") holds.
//!
//! # Fuzzing your own Rust decoder with cargo-fuzz
//!
//! Depend on `sibap-fuzzing` (and `sibap` for [`Outcome`]) from your fuzz crate and
//! compare your decoder with the reference on every input:
//!
//! ```
//! use arbitrary::Unstructured;
//! use sibap::conformance::{f32_bytes, Outcome};
//! use sibap_fuzzing::gen::{compare, Case};
//!
//! // Your decoder; here the reference itself stands in for it.
//! fn my_decoder(bytes: &[u8]) -> Outcome {
//!     match sibap::decode(bytes, sibap::DecoderOptions::default()) {
//!         Ok(d) => Outcome::Output(f32_bytes(&d.frames)),
//!         Err(e) => Outcome::Rejected { code: Some(e.code), offset: Some(e.offset), message: e.to_string(), frames_output: None },
//!     }
//! }
//!
//! // The body of `fuzz_target!(|data: &[u8]| { ... })`:
//! fn check(data: &[u8]) {
//!     let seeds = sibap_fuzzing::golden_files(); // compute once (e.g. in a OnceLock)
//!     let Ok(case) = Case::arbitrary(&mut Unstructured::new(data), &seeds) else { return };
//!     if let Some(d) = compare(&case.expected, &my_decoder(&case.bytes)) {
//!         panic!("{}: {} ({})", d.kind.name(), d.detail, case.origin);
//!     }
//! }
//! # check(&sibap_fuzzing::noise(7, 4096));
//! ```
//!
//! Without a fuzzer, [`Generator`] gives the same kind of cases from a seed:
//!
//! ```
//! use sibap_fuzzing::gen::{Expected, Generator};
//! let gen = Generator::new(42);
//! for i in 0..20 {
//!     let case = gen.case(i);
//!     match &case.expected {
//!         Expected::Decode { output, .. } => assert_eq!(output.len() % 4, 0),
//!         Expected::Reject { code, offset, .. } => assert!(*offset <= case.bytes.len() as u64 || code.name() == "LIMIT_EXCEEDED"),
//!         Expected::Inconsistent(why) => panic!("the reference disagrees with itself: {why}"),
//!     }
//! }
//! ```

use arbitrary::{Result, Unstructured};

use sibap::conformance::{f32_bytes, reference_outcome, Outcome};
use sibap::predictive::{has_stream, symbol_of, ColumnCoding, ResidualCoder, STREAM_HEAD};
use sibap::prefix::PrefixCode;
use sibap::{DecoderOptions, ErrorCode, Limits, SegmentBody, SibFile};

use crate::synth::{arbitrary_file, arbitrary_predictive_file};
use crate::{fix_crcs, noise};

/// The 8-byte SIB signature (spec 3.1).
pub const SIGNATURE: [u8; 8] = [0x8A, b'S', b'I', b'B', 0x0D, 0x0A, 0x1A, 0x0A];

/// Inputs larger than this are judged by whole-file decoding only (the one-byte
/// streaming cross-check of [`reference_outcome`] would take seconds).
const STREAM_CHECK_MAX: usize = 1 << 20;

// ---------------------------------------------------------------------------------
// Expected outcomes

/// What the reference decoder does with a file (default limits, spec 8).
#[derive(Clone, Debug, PartialEq)]
pub enum Expected {
    /// Accepted: `output` is the raw little-endian `f32` output (`n * M` values).
    Decode { output: Vec<u8>, frames: u32, dofs: u16 },
    /// Rejected with `code` at byte `offset`. `skel_ignored`: for a fault inside the
    /// `skel` payload, the output of a decoder that skips `skel` (spec 6 allows it).
    Reject { code: ErrorCode, offset: u64, message: String, skel_ignored: Option<Vec<u8>> },
    /// The reference's whole-file and one-byte streaming decoders disagree: a bug
    /// in the reference, worth reporting.
    Inconsistent(String),
}

impl Expected {
    /// The reference decoder's outcome for `bytes`.
    pub fn of(bytes: &[u8]) -> Expected {
        let outcome = if bytes.len() <= STREAM_CHECK_MAX {
            reference_outcome(bytes)
        } else {
            match sibap::decode(bytes, DecoderOptions::default()) {
                Ok(d) => Outcome::Output(f32_bytes(&d.frames)),
                Err(e) => Outcome::Rejected { code: Some(e.code), offset: Some(e.offset), message: e.to_string(), frames_output: None },
            }
        };
        match outcome {
            Outcome::Output(output) => {
                let h = sibap::read_header(bytes, &Limits::default()).ok();
                Expected::Decode { output, frames: h.as_ref().map_or(0, |h| h.frame_count), dofs: h.map_or(0, |h| h.source_dofs) }
            }
            Outcome::Rejected { code: Some(code), offset: Some(offset), message, .. } => {
                let skel_ignored = skel_ignored_output(bytes, offset);
                Expected::Reject { code, offset, message, skel_ignored }
            }
            Outcome::Rejected { message, .. } => Expected::Inconsistent(message),
            Outcome::Broken(m) => Expected::Inconsistent(m),
        }
    }

    /// Short form: `decode 25x6`, `BAD_CRC @118`.
    pub fn summary(&self) -> String {
        match self {
            Expected::Decode { frames, dofs, .. } => format!("decode {frames}x{dofs}"),
            Expected::Reject { code, offset, .. } => format!("{code} @{offset}"),
            Expected::Inconsistent(m) => format!("reference inconsistent: {m}"),
        }
    }

    pub fn is_valid(&self) -> bool {
        matches!(self, Expected::Decode { .. })
    }
}

/// For an error inside the only `skel` chunk's payload: the frames the file decodes
/// to when `skel` is skipped like an unknown ancillary chunk (renamed `skeL`, its
/// CRC recomputed). `None` otherwise.
fn skel_ignored_output(bytes: &[u8], offset: u64) -> Option<Vec<u8>> {
    let chunks = chunk_spans(bytes);
    let skels: Vec<&Span> = chunks.iter().filter(|c| &bytes[c.start + 4..c.start + 8] == b"skel").collect();
    let [c] = skels[..] else { return None };
    // A skel fault is reported inside the payload or at its end (the crc field, R-SKEL-2).
    if !(offset >= (c.start + 8) as u64 && offset <= (c.end - 4) as u64) {
        return None;
    }
    let mut renamed = bytes.to_vec();
    renamed[c.start + 7] = b'L';
    let crc = crc32fast::hash(&renamed[c.start + 4..c.end - 4]);
    renamed[c.end - 4..c.end].copy_from_slice(&crc.to_le_bytes());
    sibap::decode(&renamed, DecoderOptions::default()).ok().map(|d| f32_bytes(&d.frames))
}

// ---------------------------------------------------------------------------------
// Comparing

/// How a decoder under test disagrees with the reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    /// It decoded a file the reference rejects.
    AcceptedInvalid,
    /// It rejected a file the reference decodes.
    RejectedValid,
    /// Both decode, to different bytes.
    WrongOutput,
    /// Both reject, with different error codes.
    WrongCode,
    /// Both reject with the same code, at different offsets.
    WrongOffset,
    /// It crashed, timed out, or exited 0 without output.
    Crashed,
    /// The reference disagrees with itself ([`Expected::Inconsistent`]).
    ReferenceInconsistent,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::AcceptedInvalid => "accepted-invalid",
            Kind::RejectedValid => "rejected-valid",
            Kind::WrongOutput => "wrong-output",
            Kind::WrongCode => "wrong-code",
            Kind::WrongOffset => "wrong-offset",
            Kind::Crashed => "crashed",
            Kind::ReferenceInconsistent => "reference-inconsistent",
        }
    }
}

/// A disagreement and a sentence about it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Disagreement {
    pub kind: Kind,
    pub detail: String,
}

/// Judge `got` against the reference's `expected`, as `sibap conformance run`
/// judges a vector: outputs bit for bit; for a rejection, the code and offset when
/// the decoder reports them (a rejection without a code, or a code without an
/// offset, agrees). A decoder that skips `skel` may decode a file whose only fault
/// is inside `skel`, to the frames without it. `None` when they agree.
pub fn compare(expected: &Expected, got: &Outcome) -> Option<Disagreement> {
    let d = |kind, detail: String| Some(Disagreement { kind, detail });
    match (expected, got) {
        (Expected::Inconsistent(m), _) => d(Kind::ReferenceInconsistent, m.clone()),
        (_, Outcome::Broken(m)) => d(Kind::Crashed, m.clone()),
        (Expected::Decode { output, dofs, .. }, Outcome::Output(o)) => first_difference(o, output, *dofs as usize).and_then(|why| d(Kind::WrongOutput, why)),
        (Expected::Decode { frames, dofs, .. }, Outcome::Rejected { message, .. }) => {
            d(Kind::RejectedValid, format!("rejected a file the reference decodes to {frames}x{dofs} values: {message}"))
        }
        (Expected::Reject { skel_ignored: Some(s), .. }, Outcome::Output(o)) if s == o => None,
        (Expected::Reject { code, offset, .. }, Outcome::Output(o)) => {
            d(Kind::AcceptedInvalid, format!("decoded to {} bytes a file the reference rejects with {code} at byte {offset}", o.len()))
        }
        (Expected::Reject { code, offset, .. }, Outcome::Rejected { code: got_code, offset: got_at, message, .. }) => match (got_code, got_at) {
            (Some(c), _) if c != code => d(Kind::WrongCode, format!("reported {c}, the reference {code} at byte {offset} ({message})")),
            (Some(_), Some(at)) if at != offset => d(Kind::WrongOffset, format!("reported {code} at byte {at}, the reference at byte {offset}")),
            _ => None,
        },
    }
}

fn first_difference(got: &[u8], want: &[u8], dofs: usize) -> Option<String> {
    if got.len() != want.len() {
        return Some(format!("output is {} bytes, the reference's {} ({} values)", got.len(), want.len(), want.len() / 4));
    }
    let i = got.chunks_exact(4).zip(want.chunks_exact(4)).position(|(g, w)| g != w)?;
    let word = |b: &[u8]| u32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]]);
    let (g, w) = (word(got), word(want));
    let (frame, dof) = (i / dofs.max(1), i % dofs.max(1));
    Some(format!("value {i} (frame {frame}, DOF {dof}) is {:e} (0x{g:08X}), the reference's {:e} (0x{w:08X})", f32::from_bits(g), f32::from_bits(w)))
}

// ---------------------------------------------------------------------------------
// Cases

/// One generated file with the reference's verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    pub bytes: Vec<u8>,
    pub expected: Expected,
    /// How it was built, e.g. `synth (sparse, skel) + field HEAD+12 u32=0 (CRCs fixed)`.
    pub origin: String,
}

impl Case {
    /// A case built from arbitrary bytes (for a cargo-fuzz target): a base file from
    /// the synthesizer, from `seeds` or from the limit edges, and its mutations.
    pub fn arbitrary(u: &mut Unstructured<'_>, seeds: &[Vec<u8>]) -> Result<Case> {
        let (mut bytes, mut origin, mutable) = base_file(u, seeds)?;
        let count = if !mutable || u.ratio(1, 5)? { 0 } else { u.int_in_range(1..=3)? };
        let mut steps = Vec::new();
        for _ in 0..count {
            steps.push(mutate(u, &mut bytes)?);
        }
        if !steps.is_empty() {
            origin = format!("{origin} + {}", steps.join(" + "));
        }
        let expected = Expected::of(&bytes);
        Ok(Case { bytes, expected, origin })
    }
}

/// Seeded, deterministic cases: case `i` of seed `s` is always the same file.
#[derive(Clone, Debug)]
pub struct Generator {
    seed: u64,
    seeds: Vec<Vec<u8>>,
}

impl Generator {
    /// A generator over the synthesizer, the limit edges and [`crate::golden_files`].
    pub fn new(seed: u64) -> Generator {
        Generator { seed, seeds: crate::golden_files() }
    }

    /// Also mutate these files (e.g. the conformance vectors).
    pub fn with_seeds(mut self, files: impl IntoIterator<Item = Vec<u8>>) -> Generator {
        self.seeds.extend(files);
        self
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Number of seed files.
    pub fn seed_count(&self) -> usize {
        self.seeds.len()
    }

    /// Case `index` of this generator's seed.
    pub fn case(&self, index: u64) -> Case {
        let mix = self.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_add(1).wrapping_mul(0xD1B5_4A32_D192_ED03);
        let data = noise(mix, 16 << 10);
        match Case::arbitrary(&mut Unstructured::new(&data), &self.seeds) {
            Ok(c) => c,
            // Unreachable in practice (16 KiB of input); fall back to a seed file.
            Err(_) => {
                let bytes = self.seeds.first().cloned().unwrap_or_else(|| SIGNATURE.to_vec());
                Case { expected: Expected::of(&bytes), bytes, origin: "seed 0 (generator ran out of input)".into() }
            }
        }
    }
}

/// A base file: (bytes, origin, whether mutations make sense on it).
fn base_file(u: &mut Unstructured<'_>, seeds: &[Vec<u8>]) -> Result<(Vec<u8>, String, bool)> {
    let pick = u.int_in_range(0u8..=99)?;
    if pick < 12 {
        return limit_edge(u);
    }
    if pick < 35 && !seeds.is_empty() {
        let i = u.choose_index(seeds.len())?;
        return Ok((seeds[i].clone(), format!("seed {i}"), true));
    }
    // Predictive streams, a tenth of the cases (taken from the synthesized share, which
    // keeps its quarter of mode-2 segments; the fault cases add mode-2 streams too).
    if pick < 45 {
        return predictive_stream_case(u);
    }
    let model = arbitrary_file(u)?;
    let bytes = model.write().expect("synth models are valid");
    let features = crate::features(&model);
    Ok((bytes, format!("synth ({})", features.join(", ")), true))
}

/// A predictive file, two in three mostly mode 3: valid (a quarter of them, then
/// mutated like any base file) or with one stream damaged ([`stream_fault`]; not
/// mutated further, so the fault is what the decoder meets).
fn predictive_stream_case(u: &mut Unstructured<'_>) -> Result<(Vec<u8>, String, bool)> {
    let coder = if u.ratio(2, 3)? { ResidualCoder::Prefix } else { ResidualCoder::Rans };
    let model = arbitrary_predictive_file(u, coder)?;
    let bytes = model.write().expect("synth models are valid");
    let origin = format!("predictive {coder:?} ({})", crate::features(&model).join(", "));
    if u.ratio(1, 4)? {
        return Ok((bytes, origin, true));
    }
    Ok(match stream_fault(u, &model, &bytes)? {
        Some(fault) => (fault.bytes, format!("{origin} + {}", fault.what), false),
        None => (bytes, origin, true),
    })
}

// ---------------------------------------------------------------------------------
// Predictive streams: faults by the letter of spec 5.3.5 and 5.4.4

/// How [`stream_fault`] damaged a predictive segment's stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum StreamFaultKind {
    /// Cut to fewer bytes (mode 3: a bit is needed after the last byte, [R-PFX-3]; or
    /// nothing is left, [R-PFX-1]).
    Truncated,
    /// Mode 3: cut inside an escape's raw bits ([R-PFX-3]).
    RawBitsCut,
    /// Mode 3: a padding bit after the last item set ([R-PFX-4]).
    PaddingBit,
    /// Bytes after the stream (mode 3: [R-PFX-4]).
    TrailingBytes,
    /// Mode 3: a run symbol that passes its column's last row ([R-PFX-2]).
    RunPastLastRow,
    /// A stream length the columns rule out: none although a column has a model, some
    /// although none has, or (mode 2) not 16 plus an even count.
    WrongLength,
    /// One bit of the stream flipped: any outcome, the reference says which.
    BitFlip,
}

/// A valid file with one predictive segment's stream damaged.
#[derive(Clone, Debug)]
pub struct StreamFault {
    pub bytes: Vec<u8>,
    /// The damaged segment (index in the model).
    pub segment: usize,
    pub kind: StreamFaultKind,
    /// The error spec 5.4.4 / 5.3.5 prescribe (code, absolute offset), when the fault
    /// decides it; `None` when it depends on how the damaged bits decode.
    pub expected: Option<(ErrorCode, u64)>,
    /// E.g. `segment 2 Prefix stream: padding bit 3 set`.
    pub what: String,
}

/// Bits, most significant first, as a mode-3 stream holds them.
#[derive(Default)]
struct Bits {
    out: Vec<u8>,
    len: usize,
}

impl Bits {
    fn put(&mut self, value: u32, bits: u32) {
        for k in (0..bits).rev() {
            if self.len % 8 == 0 {
                self.out.push(0);
            }
            if (value >> k) & 1 == 1 {
                *self.out.last_mut().expect("a byte was pushed") |= 0x80 >> (self.len % 8);
            }
            self.len += 1;
        }
    }

    fn symbol(&mut self, code: &PrefixCode, s: usize) {
        self.put(code.code(s), code.length(s));
    }
}

/// A mode-3 stream written here, independently of `sibap::prefix`'s writer (the two
/// must give the same bytes): where the escapes' raw bits end, and, for a run past
/// the last row, where its code starts.
struct PrefixLayout {
    bits: Bits,
    /// For each escape, the bit after its last raw bit.
    escape_ends: Vec<usize>,
    /// The bit where the injected run's code starts.
    bad_run_at: Option<usize>,
}

/// `rows` residuals 0 of a column, longest first: runs of 16, then the binary digits
/// of the rest (the parse spec 5.4.2's weights assume, and the reference writer's).
fn put_zeros(w: &mut Bits, code: &PrefixCode, zeros: usize) {
    for _ in 0..zeros / 16 {
        w.symbol(code, 74);
    }
    for (digit, s) in [(8, 73), (4, 72), (2, 71), (1, 0)] {
        if (zeros % 16) & digit != 0 {
            w.symbol(code, s);
        }
    }
}

/// The mode-3 stream of `residuals` (row by row, `columns.len()` per row). With
/// `bad_run = Some((j, t0, n))`, predicted column `j` stops after row `t0 - 1` and
/// holds a run of `n` zeros from row `t0` instead, where `t0 + n` passes the last
/// row; the other columns are coded in full.
fn prefix_layout(columns: &[ColumnCoding], rows: usize, residuals: &[i32], bad_run: Option<(usize, usize, usize)>) -> PrefixLayout {
    let c = columns.len();
    let mut l = PrefixLayout { bits: Bits::default(), escape_ends: Vec::new(), bad_run_at: None };
    for (j, col) in columns.iter().enumerate().filter(|(_, c)| c.model != 0) {
        let code = PrefixCode::new(col.model);
        let last = match bad_run {
            Some((bj, t0, _)) if bj == j => t0,
            _ => rows,
        };
        let mut zeros = 0;
        for t in 0..last {
            let q = residuals[t * c + j];
            if q == 0 {
                zeros += 1;
                continue;
            }
            put_zeros(&mut l.bits, &code, zeros);
            zeros = 0;
            let (s, raw_bits, raw) = symbol_of(q);
            l.bits.symbol(&code, s);
            if raw_bits > 0 {
                l.bits.put(raw, raw_bits);
                l.escape_ends.push(l.bits.len);
            }
        }
        put_zeros(&mut l.bits, &code, zeros);
        if let Some((bj, _, n)) = bad_run {
            if bj == j {
                l.bad_run_at = Some(l.bits.len);
                // Symbols 71..=74 stand for 2, 4, 8, 16 zeros.
                l.bits.symbol(&code, 70 + n.trailing_zeros() as usize);
            }
        }
    }
    l
}

/// Damage the stream of one predictive segment of `model`, whose canonical bytes are
/// `bytes`, and re-frame its chunk (length and CRC right, so the damage reaches the
/// stream checks). `None` when the model has no predictive segment (or its bytes are
/// not laid out as this function expects). Mode 3 (spec 5.4.4): cut short anywhere
/// or inside an escape's raw bits ([R-PFX-3]: `BAD_STREAM` at the payload's end),
/// emptied ([R-PFX-1]: `BAD_LENGTH` at the payload), a padding bit set or bytes
/// appended ([R-PFX-4]: `BAD_STREAM` at that byte), a column's last item replaced by
/// a run past its last row ([R-PFX-2]: `BAD_STREAM` at the byte holding the run code's
/// first bit), a bit flipped. Mode 2: cut or extended (by an even count, or to a
/// length the spec rules out), emptied, a bit flipped.
pub fn stream_fault(u: &mut Unstructured<'_>, model: &SibFile, bytes: &[u8]) -> Result<Option<StreamFault>> {
    let h = &model.header;
    let segm: Vec<Span> = chunk_spans(bytes).into_iter().filter(|s| &bytes[s.start + 4..s.start + 8] == b"SEGM").collect();
    let predictive: Vec<usize> = (0..model.segments.len()).filter(|&i| matches!(model.segments[i].body, SegmentBody::Predictive { .. })).collect();
    if segm.len() != model.segments.len() || predictive.is_empty() {
        return Ok(None);
    }
    // Mostly a segment with a stream: a segment without one has only the length fault.
    let with_stream: Vec<usize> =
        predictive.iter().copied().filter(|&i| matches!(&model.segments[i].body, SegmentBody::Predictive { columns, .. } if has_stream(columns))).collect();
    let pool = if !with_stream.is_empty() && !u.ratio(1, 8)? { &with_stream } else { &predictive };
    let i = pool[u.choose_index(pool.len())?];
    let seg = &model.segments[i];
    let SegmentBody::Predictive { columns, residuals, coder, .. } = &seg.body else { return Ok(None) };
    let (m, f, rows) = (h.coded_dofs(), h.fdf as usize, seg.rows as usize);
    let span = segm[i];
    let (p0, p1) = span.payload();
    // Spec 5.3 / 5.4: o_S = 12 + 4m·a + 3c + 4rF (a predictive segment has no table).
    let stream_at = p0 + 12 + 4 * m * seg.anchor.is_some() as usize + 4 * seg.table.len() + 3 * columns.len() + 4 * rows * f;
    if stream_at > p1 {
        return Ok(None);
    }
    let stream = &bytes[stream_at..p1];
    let payload_at = p0 as u64;
    let at = stream_at as u64;
    // The stream's new bytes, what was done, and the error the spec prescribes.
    let (new, kind, what, expected): (Vec<u8>, StreamFaultKind, String, Option<(ErrorCode, u64)>) = match (coder, has_stream(columns)) {
        (_, false) => {
            let n = u.int_in_range(1usize..=4)?;
            let extra = u.bytes(n)?.to_vec();
            (extra, StreamFaultKind::WrongLength, format!("{n} stream bytes although every model is 0"), Some((ErrorCode::BadLength, payload_at)))
        }
        (ResidualCoder::Prefix, true) => {
            let full = prefix_layout(columns, rows, residuals, None);
            if full.bits.out != stream {
                // Not the layout this function knows: say nothing rather than mispredict.
                return Ok(None);
            }
            let (bits, used) = (full.bits.len, full.bits.out.len());
            // A cut to `k` bytes: nothing left is a length fault, else a bit is missing.
            let cut = |k: usize| if k == 0 { (ErrorCode::BadLength, payload_at) } else { (ErrorCode::BadStream, at + k as u64) };
            let mut choice = u.int_in_range(0u8..=6)?;
            if choice == 1 && full.escape_ends.is_empty() {
                choice = 0;
            }
            if choice == 2 && bits % 8 == 0 {
                choice = 3;
            }
            match choice {
                0 => {
                    let k = u.int_in_range(0..=used - 1)?;
                    (stream[..k].to_vec(), StreamFaultKind::Truncated, format!("cut to {k} of {used} bytes"), Some(cut(k)))
                }
                1 => {
                    // Without the byte that holds the escape's last raw bit.
                    let end = full.escape_ends[u.choose_index(full.escape_ends.len())?];
                    let k = (end - 1) / 8;
                    (stream[..k].to_vec(), StreamFaultKind::RawBitsCut, format!("cut to {k} of {used} bytes, inside an escape's raw bits"), Some(cut(k)))
                }
                2 => {
                    let pad = 8 - bits % 8;
                    let b = u.int_in_range(0..=pad - 1)?;
                    let mut s = stream.to_vec();
                    s[used - 1] |= 1 << b;
                    (s, StreamFaultKind::PaddingBit, format!("padding bit {b} of the last byte set"), Some((ErrorCode::BadStream, at + (bits / 8) as u64)))
                }
                3 => {
                    let n = u.int_in_range(1usize..=4)?;
                    let s = [stream, u.bytes(n)?].concat();
                    (s, StreamFaultKind::TrailingBytes, format!("{n} bytes after the stream"), Some((ErrorCode::BadStream, at + used as u64)))
                }
                4 => {
                    // A column's items from row t0 on replaced by a run past the last
                    // row: r - t0 < 16, so some run of 2, 4, 8 or 16 is too long.
                    let coded: Vec<usize> = (0..columns.len()).filter(|&j| columns[j].model != 0).collect();
                    let j = coded[u.choose_index(coded.len())?];
                    let t0 = u.int_in_range(rows.saturating_sub(15)..=rows - 1)?;
                    let long: Vec<usize> = [2usize, 4, 8, 16].into_iter().filter(|&n| t0 + n > rows).collect();
                    let n = long[u.choose_index(long.len())?];
                    let l = prefix_layout(columns, rows, residuals, Some((j, t0, n)));
                    let run_at = l.bad_run_at.expect("the run was written");
                    (
                        l.bits.out,
                        StreamFaultKind::RunPastLastRow,
                        format!("predicted column {j}: a run of {n} zeros at row {t0} of {rows}"),
                        Some((ErrorCode::BadStream, at + (run_at / 8) as u64)),
                    )
                }
                5 => (Vec::new(), StreamFaultKind::WrongLength, "no stream".into(), Some((ErrorCode::BadLength, payload_at))),
                _ => {
                    let b = u.int_in_range(0..=bits - 1)?;
                    let mut s = stream.to_vec();
                    s[b / 8] ^= 0x80 >> (b % 8);
                    (s, StreamFaultKind::BitFlip, format!("bit {b} of {bits} flipped"), None)
                }
            }
        }
        (ResidualCoder::Rans, true) => {
            // Mode 2's length rule: 16 (the four states) plus an even count.
            let length_ok = |len: usize| len >= STREAM_HEAD && (len - STREAM_HEAD) % 2 == 0;
            let judged = |len: usize| if length_ok(len) { None } else { Some((ErrorCode::BadLength, payload_at)) };
            match u.int_in_range(0u8..=3)? {
                0 => {
                    let k = u.int_in_range(0..=stream.len().saturating_sub(1))?;
                    (stream[..k].to_vec(), StreamFaultKind::Truncated, format!("cut to {k} of {} bytes", stream.len()), judged(k))
                }
                1 => {
                    let n = u.int_in_range(1usize..=6)?;
                    let s = [stream, u.bytes(n)?].concat();
                    let len = s.len();
                    (s, StreamFaultKind::TrailingBytes, format!("{n} bytes after the stream"), judged(len))
                }
                2 => (Vec::new(), StreamFaultKind::WrongLength, "no stream".into(), Some((ErrorCode::BadLength, payload_at))),
                _ => {
                    let b = u.int_in_range(0..=8 * stream.len() - 1)?;
                    let mut s = stream.to_vec();
                    s[b / 8] ^= 1 << (b % 8);
                    (s, StreamFaultKind::BitFlip, format!("bit {b} flipped"), None)
                }
            }
        }
    };
    let payload = [&bytes[p0..stream_at], &new[..]].concat();
    let out = [&bytes[..span.start], &crate::chunk(b"SEGM", &payload)[..], &bytes[span.end..]].concat();
    Ok(Some(StreamFault { bytes: out, segment: i, kind, expected, what: format!("segment {i} {coder:?} stream: {what}") }))
}

// ---------------------------------------------------------------------------------
// Raw building blocks for the limit edges

/// One framed chunk (length, type, payload, CRC), with a length field that may lie.
fn framed(ty: &[u8; 4], payload: &[u8]) -> Vec<u8> {
    crate::chunk(ty, payload)
}

fn file_of(chunks: &[Vec<u8>]) -> Vec<u8> {
    let mut v = SIGNATURE.to_vec();
    for c in chunks {
        v.extend_from_slice(c);
    }
    v
}

/// A `HEAD` payload; `coded` lists the coded source DOFs in column order.
#[allow(clippy::too_many_arguments)]
fn head(profile: u8, index_bits: u8, frames: u32, source_dofs: u16, coded: &[u16], fdf: u16, segment_frames: u16, pose: impl Fn(usize) -> f32) -> Vec<u8> {
    let mut p = vec![1u8, 0, profile, index_bits];
    p.extend_from_slice(&30u32.to_le_bytes());
    p.extend_from_slice(&1u32.to_le_bytes());
    p.extend_from_slice(&frames.to_le_bytes());
    p.extend_from_slice(&source_dofs.to_le_bytes());
    p.extend_from_slice(&(coded.len() as u16).to_le_bytes());
    p.extend_from_slice(&fdf.to_le_bytes());
    p.extend_from_slice(&segment_frames.to_le_bytes());
    let mut mask = vec![0u8; (source_dofs as usize).div_ceil(8)];
    for &k in coded {
        mask[k as usize / 8] |= 1 << (k % 8);
    }
    p.extend_from_slice(&mask);
    for &k in coded {
        p.extend_from_slice(&k.to_le_bytes());
    }
    for k in 0..source_dofs as usize {
        p.extend_from_slice(&pose(k).to_le_bytes());
    }
    p
}

/// A dense segment (mode 0) without anchor: `table`, then `rows` rows of `floats`
/// f32 values and `indices` indices of `width` bytes.
fn dense_segment(first_frame: u32, rows: u16, table: &[f32], row: &dyn Fn(usize, &mut Vec<u8>)) -> Vec<u8> {
    let mut p = first_frame.to_le_bytes().to_vec();
    p.extend_from_slice(&rows.to_le_bytes());
    p.extend_from_slice(&[0, 0]);
    p.extend_from_slice(&(table.len() as u32).to_le_bytes());
    for v in table {
        p.extend_from_slice(&v.to_le_bytes());
    }
    for t in 0..rows as usize {
        row(t, &mut p);
    }
    p
}

/// A valid file with all-float coded columns: `n` frames, one segment per
/// `segment_frames`, each float a small step.
fn float_file(profile: u8, frames: u32, source_dofs: u16, coded: &[u16], segment_frames: u16, extra: Vec<Vec<u8>>) -> Vec<u8> {
    let m = coded.len() as u16;
    let mut chunks = vec![framed(b"HEAD", &head(profile, 8, frames, source_dofs, coded, m, segment_frames, |k| (k % 17) as f32 * 0.5))];
    chunks.extend(extra);
    let mut first = 1u32;
    while first < frames {
        let rows = (segment_frames as u32).min(frames - first) as u16;
        let seg = dense_segment(first, rows, &[], &|t, p| {
            for j in 0..m as usize {
                p.extend_from_slice(&(((t + j) % 5) as f32 * 0.25 - 0.5).to_le_bytes());
            }
        });
        chunks.push(framed(b"SEGM", &seg));
        first += rows as u32;
    }
    chunks.push(framed(b"DONE", &[]));
    file_of(&chunks)
}

/// A `skel` payload of `joints` joints in a chain, without channels.
fn chain_skel(joints: u16) -> Vec<u8> {
    let mut p = vec![0u8, 0];
    p.extend_from_slice(&joints.to_le_bytes());
    p.extend_from_slice(&0f32.to_le_bytes());
    for i in 0..joints as usize {
        let name = format!("j{i}");
        p.push(name.len() as u8);
        p.extend_from_slice(name.as_bytes());
        let parent: u16 = if i == 0 { 0xFFFF } else { (i - 1) as u16 };
        p.extend_from_slice(&parent.to_le_bytes());
        p.extend_from_slice(&[0u8; 24]);
        p.push(0); // axis_order
        p.push((i + 1).min(5) as u8); // level
        p.push(0); // has_end_site
        p.push(0); // channel_count
    }
    p
}

/// Files at and one past the limits of spec 8 and the ranges of spec 4.
fn limit_edge(u: &mut Unstructured<'_>) -> Result<(Vec<u8>, String, bool)> {
    let limits = Limits::default();
    let past = u.arbitrary::<bool>()?;
    let (tag, edge) = if past { ("past", 1u32) } else { ("at", 0u32) };
    let which = u.int_in_range(0u8..=8)?;
    let coded: Vec<u16> = (0..u.int_in_range(0u16..=3)?).map(|j| j * 3).collect();
    let frames = u.int_in_range(1u32..=4)?;
    let out = match which {
        0 => {
            let m = (limits.max_source_dofs + edge) as u16;
            (float_file(0, frames, m, &coded, 2, vec![]), format!("limit: source_dofs {tag} max_source_dofs ({m})"), true)
        }
        1 => {
            let n = limits.max_frames + edge;
            let bytes = file_of(&[framed(b"HEAD", &head(0, 8, n, 1, &[], 0, 65535, |_| 1.0)), framed(b"DONE", &[])]);
            (bytes, format!("limit: frame_count {tag} max_frames ({n}), then DONE"), false)
        }
        2 => {
            let m: u16 = 1 << u.int_in_range(0u32..=10)?;
            let n = (limits.max_decoded_bytes / 4 / m as u64) as u32 + edge;
            let bytes = file_of(&[framed(b"HEAD", &head(0, 8, n, m, &[], 0, 65535, |_| 0.0)), framed(b"DONE", &[])]);
            (bytes, format!("limit: 4*n*M {tag} max_decoded_bytes (n {n}, M {m}), then DONE"), false)
        }
        3 => {
            let j = (limits.max_joints + edge) as u16;
            (float_file(0, frames, 4, &coded, 3, vec![framed(b"skel", &chain_skel(j))]), format!("limit: skel joint_count {tag} max_joints ({j})"), true)
        }
        4 => {
            // A chunk length at the limit is a real 16 MiB chunk (rarely built); past
            // it, the length alone is judged before the payload is awaited.
            let len = limits.max_chunk_bytes + edge;
            if past || !u.ratio(1, 16)? {
                let len = if past { len } else { len - u.int_in_range(1u32..=8)? };
                let mut bytes = float_file(0, frames, 2, &coded, 2, vec![]);
                let done = bytes.len() - 12;
                let mut anc = len.to_le_bytes().to_vec();
                anc.extend_from_slice(b"zzzz");
                bytes.splice(done..done, anc);
                bytes.truncate(done + 8 + u.int_in_range(0usize..=64)?);
                (bytes, format!("limit: chunk length {len} near max_chunk_bytes, payload cut short"), false)
            } else {
                let anc = framed(b"bigz", &vec![0u8; len as usize]);
                (float_file(0, frames, 2, &coded, 2, vec![anc]), format!("limit: chunk length at max_chunk_bytes ({len})"), false)
            }
        }
        5 => {
            let m = (296 + edge) as u16;
            (float_file(1, frames, m, &coded, 2, vec![]), format!("range: profile 1 source_dofs {m}"), true)
        }
        6 => {
            // index_bits 16 (valid), 17 (past) or 0.
            let b: u8 = if past {
                if u.arbitrary()? {
                    17
                } else {
                    0
                }
            } else {
                16
            };
            let c: Vec<u16> = vec![0, 1];
            let mut chunks = vec![framed(b"HEAD", &head(0, b, 3, 2, &c, 0, 2, |_| 0.0))];
            chunks.push(framed(
                b"SEGM",
                &dense_segment(1, 2, &[0.5, -0.0, 1.0], &|t, p| {
                    for j in 0..2u16 {
                        p.extend_from_slice(&((t as u16 + j) % 3).to_le_bytes()[..if b > 8 { 2 } else { 1 }]);
                    }
                }),
            ));
            chunks.push(framed(b"DONE", &[]));
            (file_of(&chunks), format!("range: index_bits {b}"), true)
        }
        _ => {
            // table_len at 2^b and one past, small b.
            let b = u.int_in_range(1u8..=4)?;
            let len = (1usize << b) + edge as usize;
            let table: Vec<f32> = (0..len).map(|i| i as f32 * 0.125).collect();
            let c: Vec<u16> = vec![1, 0];
            let mut chunks = vec![framed(b"HEAD", &head(0, b, 3, 3, &c, 0, 4, |k| k as f32))];
            chunks.push(framed(
                b"SEGM",
                &dense_segment(1, 2, &table, &|t, p| {
                    for j in 0..2usize {
                        p.push((((t + j) * 7) % (1usize << b)) as u8);
                    }
                }),
            ));
            chunks.push(framed(b"DONE", &[]));
            (file_of(&chunks), format!("range: table_len {len} with index_bits {b}"), true)
        }
    };
    Ok(out)
}

// ---------------------------------------------------------------------------------
// Mutations

/// A chunk whose framing is intact: `[start, end)` covers length, type, payload, CRC.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    fn payload(&self) -> (usize, usize) {
        (self.start + 8, self.end - 4)
    }
}

/// The chunks of `bytes` after the signature whose framing is intact, in order;
/// stops at the first that runs past the end.
pub fn chunk_spans(bytes: &[u8]) -> Vec<Span> {
    let mut out = Vec::new();
    let mut at = 8usize;
    while at + 12 <= bytes.len() {
        let len = u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as usize;
        if len > bytes.len() - at - 12 {
            break;
        }
        out.push(Span { start: at, end: at + 12 + len });
        at += 12 + len;
    }
    out
}

fn put(bytes: &mut [u8], at: usize, value: &[u8]) {
    for (k, b) in value.iter().enumerate() {
        if let Some(slot) = bytes.get_mut(at + k) {
            *slot = *b;
        }
    }
}

fn read_le(bytes: &[u8], at: usize, width: usize) -> u32 {
    (0..width).map(|k| (*bytes.get(at + k).unwrap_or(&0) as u32) << (8 * k)).fold(0, |a, b| a | b)
}

/// An interesting integer of `width` bytes, near `old`.
fn interesting(u: &mut Unstructured<'_>, old: u32, width: usize) -> Result<u32> {
    let max = if width >= 4 { u32::MAX } else { (1u32 << (8 * width)) - 1 };
    Ok(match u.int_in_range(0u8..=11)? {
        0 => 0,
        1 => 1,
        2 => max,
        3 => max / 2 + 1,
        4 | 5 => old.wrapping_add(1) & max,
        6 | 7 => old.wrapping_sub(1) & max,
        8 => old.wrapping_add(u.int_in_range(2u32..=16)?) & max,
        9 => *u.choose(&[2u32, 3, 5, 7, 8, 16, 255, 256, 296, 297, 1024, 1025, 65535, 65536])? & max,
        10 => old ^ (1 << u.int_in_range(0..=(8 * width as u32 - 1))?),
        _ => u.int_in_range(0..=max)?,
    })
}

fn special_f32(u: &mut Unstructured<'_>) -> Result<u32> {
    Ok(*u.choose(&[0x7FC0_0000u32, 0x7F80_0000, 0xFF80_0000, 0x8000_0000, 0x0000_0001, 0x0080_0000, 0x7F7F_FFFF, 0xFF7F_FFFF, 0x7FA0_0001, 0x3F80_0000])?)
}

/// Known field offsets (in the payload) and widths of a chunk type.
fn fields(ty: &[u8]) -> &'static [(usize, usize)] {
    match ty {
        b"HEAD" => &[(0, 1), (1, 1), (2, 1), (3, 1), (4, 4), (8, 4), (12, 4), (16, 2), (18, 2), (20, 2), (22, 2), (24, 1), (25, 1)],
        b"SEGM" => &[(0, 4), (4, 2), (6, 1), (7, 1), (8, 4), (12, 1), (12, 2)],
        b"skel" => &[(0, 1), (1, 1), (2, 2), (4, 4), (8, 1), (9, 1), (10, 2), (11, 2)],
        _ => &[],
    }
}

/// Apply one mutation; returns its description.
fn mutate(u: &mut Unstructured<'_>, bytes: &mut Vec<u8>) -> Result<String> {
    let spans = chunk_spans(bytes);
    let fix = |b: &mut Vec<u8>| fix_crcs(b);
    if spans.is_empty() || bytes.len() < 8 {
        // Nothing structured left: a raw byte change.
        if bytes.is_empty() {
            bytes.extend_from_slice(&SIGNATURE[..u.int_in_range(0..=8)?]);
            return Ok("signature prefix".into());
        }
        let i = u.choose_index(bytes.len())?;
        bytes[i] ^= 1 << u.int_in_range(0u8..=7)?;
        return Ok(format!("flip byte {i}"));
    }
    let pick_span = |u: &mut Unstructured<'_>| -> Result<Span> { Ok(spans[u.choose_index(spans.len())?]) };
    let ty_of = |b: &[u8], s: &Span| String::from_utf8_lossy(&b[s.start + 4..s.start + 8]).into_owned();
    Ok(match u.int_in_range(0u8..=99)? {
        // Field-level overwrite, CRCs repaired (mostly).
        0..=34 => {
            let s = pick_span(u)?;
            let ty = bytes[s.start + 4..s.start + 8].to_vec();
            let (p0, p1) = s.payload();
            let known = fields(&ty);
            let (off, width) = if !known.is_empty() && u.ratio(2, 3)? {
                *u.choose(known)?
            } else if p1 > p0 {
                (u.int_in_range(0..=p1 - p0 - 1)?, *u.choose(&[1usize, 2, 4])?)
            } else {
                (0, 1)
            };
            let at = p0 + off;
            let v = if u.ratio(1, 6)? { special_f32(u)? } else { interesting(u, read_le(bytes, at, width), width)? };
            put(bytes, at, &v.to_le_bytes()[..width]);
            let repaired = u.ratio(7, 8)?;
            if repaired {
                fix(bytes);
            }
            format!("field {}+{off} u{}={v}{}", ty_of(bytes, &s), 8 * width, if repaired { " (CRCs fixed)" } else { "" })
        }
        // A non-finite or special f32 at a 4-aligned payload position.
        35..=44 => {
            let s = pick_span(u)?;
            let (p0, p1) = s.payload();
            if p1 < p0 + 4 {
                return Ok("no-op (payload too short for an f32)".into());
            }
            let off = 4 * u.int_in_range(0..=(p1 - p0 - 4) / 4)?;
            let v = special_f32(u)?;
            put(bytes, p0 + off, &v.to_le_bytes());
            fix(bytes);
            format!("f32 {}+{off}=0x{v:08X} (CRCs fixed)", ty_of(bytes, &s))
        }
        // A bit flip anywhere, CRC not repaired.
        45..=51 => {
            let i = u.choose_index(bytes.len())?;
            let bit = u.int_in_range(0u8..=7)?;
            bytes[i] ^= 1 << bit;
            format!("flip bit {bit} of byte {i}")
        }
        // Truncation: anywhere, or near a chunk boundary.
        52..=58 => {
            let at = if u.arbitrary()? {
                let s = pick_span(u)?;
                (s.end as i64 + u.int_in_range(-5i64..=1)?).clamp(0, bytes.len() as i64) as usize
            } else {
                u.int_in_range(0..=bytes.len())?
            };
            bytes.truncate(at);
            format!("truncate to {at} bytes")
        }
        59..=63 => {
            let s = pick_span(u)?;
            let t = ty_of(bytes, &s);
            bytes.drain(s.start..s.end);
            format!("remove chunk {t}@{}", s.start)
        }
        64..=69 => {
            let s = pick_span(u)?;
            let copy = bytes[s.start..s.end].to_vec();
            let to = spans[u.choose_index(spans.len())?].end;
            bytes.splice(to..to, copy);
            format!("duplicate chunk {}@{} at {to}", ty_of(bytes, &s), s.start)
        }
        70..=74 => {
            let (i, j) = (u.choose_index(spans.len())?, u.choose_index(spans.len())?);
            let (a, b) = (spans[i.min(j)], spans[i.max(j)]);
            if a == b {
                return Ok("no-op (swap a chunk with itself)".into());
            }
            let (ca, cb) = (bytes[a.start..a.end].to_vec(), bytes[b.start..b.end].to_vec());
            let middle = bytes[a.end..b.start].to_vec();
            let tail = [cb, middle, ca].concat();
            bytes.splice(a.start..b.end, tail);
            format!("swap chunks at {} and {}", a.start, b.start)
        }
        75..=82 => {
            let (ty, what): ([u8; 4], &str) = match u.int_in_range(0u8..=6)? {
                0 | 1 => ([u.int_in_range(b'a'..=b'z')?, b'x', b'Y', b'z'], "unknown ancillary"),
                2 => ([u.int_in_range(b'A'..=b'Z')?, b'X', b'y', b'Z'], "unknown critical"),
                3 => ([b'a', u.int_in_range(0u8..=64)?, b'c', b'd'], "non-letter type"),
                4 => (*b"skel", "skel"),
                5 => (*b"DONE", "DONE"),
                _ => (*b"HEAD", "HEAD"),
            };
            let len = if ty == *b"DONE" { u.int_in_range(0usize..=2)? } else { u.int_in_range(0usize..=24)? };
            let payload = u.bytes(len)?.to_vec();
            let c = framed(&ty, &payload);
            let to = if u.ratio(1, 8)? { 8 } else { spans[u.choose_index(spans.len())?].end };
            bytes.splice(to..to, c);
            format!("insert {what} chunk {} ({len} bytes) at {to}", String::from_utf8_lossy(&ty))
        }
        83..=85 => {
            let n = u.int_in_range(1usize..=12)?;
            let extra = u.bytes(n)?.to_vec();
            bytes.extend_from_slice(&extra);
            format!("append {n} bytes")
        }
        // Re-framed payload change: bytes inserted into or removed from a payload,
        // `length` updated and the CRC recomputed.
        86..=92 => {
            let s = pick_span(u)?;
            let (p0, p1) = s.payload();
            let at = u.int_in_range(p0..=p1)?;
            let plen = p1 - p0;
            let (what, delta) = if u.arbitrary()? && p1 > at {
                let n = u.int_in_range(1..=(p1 - at).min(16))?;
                bytes.drain(at..at + n);
                (format!("remove {n} payload bytes"), -(n as i64))
            } else {
                let n = u.int_in_range(1usize..=16)?;
                let ins = u.bytes(n)?.to_vec();
                bytes.splice(at..at, ins);
                (format!("insert {n} payload bytes"), n as i64)
            };
            set_length(bytes, s.start, plen, delta);
            fix(bytes);
            format!("{what} at {at} of {} (re-framed)", ty_of(bytes, &s))
        }
        93..=95 => {
            let s = pick_span(u)?;
            let d = *u.choose(&[-4i64, -1, 1, 4, 12])?;
            let old = read_le(bytes, s.start, 4) as i64;
            let new = (old + d).max(0) as u32;
            put(bytes, s.start, &new.to_le_bytes());
            let repaired = u.arbitrary()?;
            if repaired {
                fix(bytes);
            }
            format!("length of chunk at {} {old}->{new}{}", s.start, if repaired { " (CRCs fixed)" } else { "" })
        }
        96..=97 => {
            let s = pick_span(u)?;
            let k = u.int_in_range(0usize..=3)?;
            bytes[s.start + 4 + k] ^= 0x20;
            fix(bytes);
            format!("case flip of type byte {k} of chunk at {} (CRCs fixed)", s.start)
        }
        _ => {
            if u.arbitrary()? {
                let i = u.int_in_range(0usize..=7)?;
                bytes[i] ^= 1 << u.int_in_range(0u8..=7)?;
                format!("damage signature byte {i}")
            } else {
                let n = u.int_in_range(0usize..=7)?;
                bytes.truncate(n);
                format!("truncate inside the signature ({n} bytes)")
            }
        }
    })
}

/// The chunk at `start` had payload length `old_len`; `delta` bytes were added
/// (negative: removed) inside it. Fix its `length` field.
fn set_length(bytes: &mut [u8], start: usize, old_len: usize, delta: i64) {
    let new = (old_len as i64 + delta).max(0) as u32;
    put(bytes, start, &new.to_le_bytes());
}

// ---------------------------------------------------------------------------------
// Shrinking

/// Reduce `bytes` while `keep` holds (it holds for `bytes`), trying at most
/// `budget` candidates: whole chunks removed; the tail cut; payload ranges removed
/// with the chunk re-framed (`length` updated, a correct CRC kept correct); then
/// raw byte ranges removed, as they are and with the CRCs repaired. Each pass
/// halves the range size down to one byte and repeats while anything shrank.
pub fn shrink(bytes: &[u8], budget: usize, keep: &mut dyn FnMut(&[u8]) -> bool) -> Vec<u8> {
    let mut best = bytes.to_vec();
    let mut tries = 0usize;
    // 0. For a valid file, smaller valid models first: no skel, no ancillary chunks,
    // fewer segments, fewer rows.
    if let Some(small) = shrink_model(&best, budget, &mut tries, keep) {
        best = small;
    }
    let mut attempt = |cand: Vec<u8>, best: &mut Vec<u8>, tries: &mut usize| -> bool {
        if *tries >= budget || cand.len() >= best.len() {
            return false;
        }
        *tries += 1;
        if keep(&cand) {
            *best = cand;
            true
        } else {
            false
        }
    };
    loop {
        let before = best.len();
        // 1. Whole chunks, last first.
        let mut i = chunk_spans(&best).len();
        while i > 0 {
            i -= 1;
            let spans = chunk_spans(&best);
            let Some(s) = spans.get(i) else { continue };
            let mut cand = best.clone();
            cand.drain(s.start..s.end);
            attempt(cand, &mut best, &mut tries);
        }
        // 2. The tail.
        let mut cut = best.len() / 2;
        while cut > 0 {
            if cut > best.len() {
                cut = best.len() / 2;
                continue;
            }
            let cand = best[..best.len() - cut].to_vec();
            if !attempt(cand, &mut best, &mut tries) {
                cut /= 2;
            }
        }
        // 3. Payload ranges, re-framed.
        let mut k = 0;
        while k < chunk_spans(&best).len() {
            let s = chunk_spans(&best)[k];
            let mut size = (s.end - s.start - 12) / 2;
            while size > 0 && tries < budget {
                let mut off = 0;
                let mut shrunk = false;
                while let Some(&s) = chunk_spans(&best).get(k) {
                    let plen = s.end - s.start - 12;
                    if off + size > plen || tries >= budget {
                        break;
                    }
                    let crc_ok = crc32fast::hash(&best[s.start + 4..s.end - 4]).to_le_bytes() == best[s.end - 4..s.end];
                    let mut cand = best.clone();
                    cand.drain(s.start + 8 + off..s.start + 8 + off + size);
                    set_length(&mut cand, s.start, plen, -(size as i64));
                    if crc_ok {
                        let end = s.end - size;
                        let crc = crc32fast::hash(&cand[s.start + 4..end - 4]);
                        cand[end - 4..end].copy_from_slice(&crc.to_le_bytes());
                    }
                    if attempt(cand, &mut best, &mut tries) {
                        shrunk = true;
                    } else {
                        off += size;
                    }
                }
                if !shrunk {
                    size /= 2;
                }
            }
            k += 1;
        }
        // 4. Raw ranges, as they are and with the CRCs repaired.
        let mut size = best.len() / 4;
        while size > 0 && tries < budget {
            let mut off = 0;
            while off + size <= best.len() && tries < budget {
                let mut cand = best.clone();
                cand.drain(off..off + size);
                if attempt(cand.clone(), &mut best, &mut tries) {
                    continue;
                }
                fix_crcs(&mut cand);
                if !attempt(cand, &mut best, &mut tries) {
                    off += size;
                }
            }
            size /= 2;
        }
        if best.len() >= before || tries >= budget {
            return best;
        }
    }
}

/// Model-level reductions of a file both reference readers accept; `None` when the
/// file does not read as a model or nothing smaller keeps `keep`.
fn shrink_model(bytes: &[u8], budget: usize, tries: &mut usize, keep: &mut dyn FnMut(&[u8]) -> bool) -> Option<Vec<u8>> {
    let mut model = SibFile::read(bytes, &Limits::unlimited()).ok()?;
    let mut best: Option<Vec<u8>> = None;
    let mut len = bytes.len();
    let mut progress = true;
    while progress && *tries < budget {
        progress = false;
        let mut candidates: Vec<SibFile> = Vec::new();
        if model.skeleton.is_some() {
            let mut c = model.clone();
            c.skeleton = None;
            candidates.push(c);
        }
        if !model.ancillary.is_empty() {
            let mut c = model.clone();
            c.ancillary.clear();
            candidates.push(c);
        }
        if let Some(last) = model.segments.last() {
            let mut c = model.clone();
            c.header.frame_count = last.first_frame;
            c.segments.pop();
            c.ancillary.retain(|a| a.after_segments <= c.segments.len());
            candidates.push(c);
            if last.rows > 1 {
                candidates.push(fewer_rows(&model, (last.rows / 2).max(1)));
            }
            if model.segments.len() > 2 {
                // Keep only the first segment.
                let mut c = model.clone();
                c.segments.truncate(1);
                c.header.frame_count = 1 + c.segments[0].rows as u32;
                c.ancillary.retain(|a| a.after_segments <= 1);
                candidates.push(c);
            }
        }
        for c in candidates {
            if *tries >= budget {
                break;
            }
            let Ok(b) = c.write() else { continue };
            if b.len() >= len {
                continue;
            }
            *tries += 1;
            if keep(&b) {
                len = b.len();
                best = Some(b);
                model = c;
                progress = true;
                break;
            }
        }
    }
    best
}

/// `model` with its last segment cut to `rows` rows (and the frame count with it).
fn fewer_rows(model: &SibFile, rows: u16) -> SibFile {
    let mut c = model.clone();
    let h = c.header.clone();
    let (m, f) = (h.coded_dofs(), h.fdf as usize);
    let seg = c.segments.last_mut().expect("a segment");
    let r = rows as usize;
    seg.body = match &seg.body {
        SegmentBody::Dense { floats, indices } => SegmentBody::Dense { floats: floats[..r * f].to_vec(), indices: indices[..r * (m - f)].to_vec() },
        SegmentBody::Sparse { masks, floats, indices } => {
            let ml = m.div_ceil(8);
            let (mut nf, mut ni) = (0, 0);
            for row in masks.chunks(ml.max(1)).take(if ml == 0 { 0 } else { r }) {
                for j in 0..m {
                    if row[j / 8] >> (j % 8) & 1 == 1 {
                        if j < f {
                            nf += 1;
                        } else {
                            ni += 1;
                        }
                    }
                }
            }
            SegmentBody::Sparse { masks: masks[..r * ml].to_vec(), floats: floats[..nf].to_vec(), indices: indices[..ni].to_vec() }
        }
        // The same coder: a smaller mode-3 file stays mode 3.
        SegmentBody::Predictive { columns, floats, residuals, coder } => SegmentBody::Predictive {
            columns: columns.clone(),
            floats: floats[..r * f].to_vec(),
            residuals: residuals[..r * columns.len()].to_vec(),
            coder: *coder,
        },
    };
    seg.rows = rows;
    c.header.frame_count = seg.first_frame + rows as u32;
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generation_is_deterministic_and_varied() {
        let g = Generator::new(3);
        let (a, b) = (g.case(5), g.case(5));
        assert_eq!(a, b);
        let cases: Vec<Case> = (0..300).map(|i| g.case(i)).collect();
        let valid = cases.iter().filter(|c| c.expected.is_valid()).count();
        assert!(valid > 30 && valid < 270, "{valid} of 300 valid");
        for c in &cases {
            assert!(!matches!(c.expected, Expected::Inconsistent(_)), "{}: {:?}", c.origin, c.expected);
        }
        let codes: std::collections::BTreeSet<_> = cases
            .iter()
            .filter_map(|c| match &c.expected {
                Expected::Reject { code, .. } => Some(*code),
                _ => None,
            })
            .collect();
        assert!(codes.len() >= 12, "only {codes:?}");
    }

    #[test]
    fn shrink_keeps_the_predicate() {
        let g = Generator::new(1);
        let case = (0..200).map(|i| g.case(i)).find(|c| matches!(c.expected, Expected::Reject { code: ErrorCode::BadCrc, .. })).unwrap();
        let small = shrink(&case.bytes, 2000, &mut |b| matches!(Expected::of(b), Expected::Reject { code: ErrorCode::BadCrc, .. }));
        assert!(small.len() <= 24, "{} bytes", small.len());
        assert!(matches!(Expected::of(&small), Expected::Reject { code: ErrorCode::BadCrc, .. }));
    }
}
