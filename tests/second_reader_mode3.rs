//! The two readers agree on mode-3 segments (SIB 1.4, spec 5.4): the reference
//! decoder (`sibap::decode`, whose stream reader is `src/prefix.rs`) and the model
//! reader (`SibFile::read`, whose reader is `src/model_prefix.rs`, written from the
//! spec alone) give the same frames bit for bit, or the same error code and offset,
//!
//! - on random mode-3 files written by the canonical writer (model-0 columns between
//!   coded ones, runs of zeros, escapes up to `|q| = 2^24 - 1`, anchors, float
//!   columns, mode-2 segments mixed in, and one segment big enough that the decoder
//!   cannot cache its residuals), which also decode to the frames of the same file
//!   with every segment in mode 2 (5.4: only the stream differs);
//! - on byte-mutated copies of them (CRCs repaired), the mutations aimed at the
//!   streams two times in three;
//! - on the conformance vectors of mode 3 (`*pfx*`), where both give the manifest's
//!   expected result.
//!
//! The model's bounded-memory path (`check_stream`, then `RowReader`), which the
//! validator and `inspect` run, is compared too: the validator reports no
//! `E_READERS_DISAGREE`, and `inspect` reports the decoder's error.

use sibap::format::{FileHeader, Profile};
use sibap::predictive::{ColumnCoding, Predictor, ResidualCoder};
use sibap::{decode, DecoderOptions, ErrorCode, FrameRate, Limits, Recovery, Segment, SegmentBody, SibFile};

type Outcome = Result<Vec<u32>, (ErrorCode, u64)>;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn via_decoder(bytes: &[u8]) -> Outcome {
    let opts = DecoderOptions::default().with_limits(Limits::default()).with_recovery(Recovery::Strict);
    decode(bytes, opts).map(|d| bits(&d.frames)).map_err(|e| (e.code, e.offset))
}

fn via_model(bytes: &[u8]) -> Outcome {
    SibFile::read(bytes, &Limits::default()).map(|f| bits(&f.frames())).map_err(|e| (e.code, e.offset))
}

/// xorshift64*: deterministic, no dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One column's residuals: runs of 1..40 zeros, small values, escapes.
fn residuals_of_column(rng: &mut Rng, rows: usize) -> Vec<i32> {
    let mut out = Vec::with_capacity(rows);
    while out.len() < rows {
        let sign = if rng.below(2) == 0 { 1 } else { -1 };
        match rng.below(8) {
            0 | 1 => out.extend(std::iter::repeat_n(0, 1 + rng.below(40))),
            2 => {
                let e = 4 + rng.below(20) as u32;
                out.push(sign * ((1u32 << e) + rng.below(1 << e) as u32).min((1 << 24) - 1) as i32);
            }
            3 => out.push(sign * [16, (1 << 24) - 1][rng.below(2)]),
            _ => out.push(rng.below(31) as i32 - 15),
        }
    }
    out.truncate(rows);
    out
}

/// A random valid SIB 1.4 model, mostly mode 3. `big`: one predicted segment of
/// 4000 rows x 70 columns, over the decoder's 1 MiB residual cache.
fn random_file(rng: &mut Rng, big: bool) -> SibFile {
    let (m, nd, segments) = if big { (72, 4000, 2) } else { (1 + rng.below(8), 1 + rng.below(40), 1 + rng.below(4)) };
    let f = if big { 2 } else { rng.below(m + 1).min(rng.below(m + 1)) };
    let source_dofs = m + rng.below(3);
    let mut order: Vec<u16> = (0..source_dofs as u16).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
    order.truncate(m);
    let frame_count = 1 + (segments - 1) * nd + 1 + rng.below(nd);
    let header = FileHeader {
        version_minor: 4,
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: frame_count as u32,
        source_dofs: source_dofs as u16,
        fdf: f as u16,
        segment_frames: nd as u16,
        column_order: order,
        initial_pose: (0..source_dofs).map(|k| k as f32 * 0.375 - 1.0).collect(),
    };
    let segments = (0..header.segment_count())
        .map(|s| {
            let rows = header.rows_of_segment(s);
            let columns: Vec<ColumnCoding> = (f..m)
                .map(|_| ColumnCoding {
                    step_code: 40 + rng.below(120) as u8,
                    predictor: Predictor::ALL[rng.below(3)],
                    model: if rng.below(4) == 0 { 0 } else { 1 + rng.below(240) as u8 },
                })
                .collect();
            let mut residuals = vec![0; rows * columns.len()];
            for (j, _) in columns.iter().enumerate().filter(|(_, c)| c.model != 0) {
                for (t, q) in residuals_of_column(rng, rows).into_iter().enumerate() {
                    residuals[t * columns.len() + j] = q;
                }
            }
            let floats = (0..rows * f).map(|_| (rng.below(65) as f32 - 32.0) * 0.0625).collect();
            let coder = if rng.below(5) == 0 { ResidualCoder::Rans } else { ResidualCoder::Prefix };
            Segment {
                first_frame: (1 + s * nd) as u32,
                rows: rows as u16,
                anchor: (rng.below(3) == 0).then(|| (0..m).map(|j| j as f32 * 0.5).collect()),
                table: Vec::new(),
                body: SegmentBody::Predictive { columns, floats, residuals, coder },
            }
        })
        .collect();
    SibFile { header, skeleton: None, segments, ancillary: Vec::new() }
}

/// The same file with every predictive segment in mode 2.
fn as_mode2(file: &SibFile) -> SibFile {
    let mut file = file.clone();
    for seg in &mut file.segments {
        if let SegmentBody::Predictive { coder, .. } = &mut seg.body {
            *coder = ResidualCoder::Rans;
        }
    }
    file
}

/// The chunks of a well-framed file: (chunk offset, type, payload length).
fn chunks(bytes: &[u8]) -> Vec<(usize, [u8; 4], usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 12 <= bytes.len() {
        let len = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        if len > bytes.len() - at - 12 {
            break;
        }
        out.push((at, bytes[at + 4..at + 8].try_into().unwrap(), len));
        at += 12 + len;
    }
    out
}

/// Recompute the CRC of every chunk whose framing is intact.
fn fix_crcs(bytes: &mut [u8]) {
    for (at, _, len) in chunks(bytes) {
        let crc = crc32fast::hash(&bytes[at + 4..at + 8 + len]);
        bytes[at + 8 + len..at + 12 + len].copy_from_slice(&crc.to_le_bytes());
    }
}

/// The byte range of each mode-3 stream: (first byte, end), file offsets.
fn streams(bytes: &[u8], h: &FileHeader) -> Vec<(usize, usize)> {
    let (m, f) = (h.coded_dofs(), h.fdf as usize);
    chunks(bytes)
        .into_iter()
        .filter(|(at, ty, len)| ty == b"SEGM" && *len >= 12 && bytes[at + 14] == 3)
        .map(|(at, _, len)| {
            let p = at + 8;
            let rows = u16::from_le_bytes([bytes[p + 4], bytes[p + 5]]) as usize;
            let anchored = (bytes[p + 7] & 1) as usize;
            (p + 12 + 4 * m * anchored + 3 * (m - f) + 4 * rows * f, p + len)
        })
        .filter(|(start, end)| start < end)
        .collect()
}

/// One mutation, in a mode-3 stream two times in three: a bit flipped, a byte set,
/// a byte inserted or removed (the chunk length kept right), the file cut.
fn mutate(rng: &mut Rng, bytes: &mut Vec<u8>, h: &FileHeader) {
    let targets = streams(bytes, h);
    let (lo, hi) = match rng.below(3) {
        0 | 1 if !targets.is_empty() => targets[rng.below(targets.len())],
        _ => (0, bytes.len()),
    };
    // The stream's last bytes (padding, trailing bytes) as often as any other place.
    let pos = if rng.below(3) == 0 { hi - 1 - rng.below((hi - lo).min(4)) } else { lo + rng.below(hi - lo) };
    let chunk = chunks(bytes).into_iter().find(|(at, _, len)| (at + 8..at + 8 + len).contains(&pos));
    match rng.below(8) {
        0..=2 => bytes[pos] ^= 1 << rng.below(8),
        3 => bytes[pos] = [0, 0x80, 0xFF, rng.next() as u8][rng.below(4)],
        4 | 5 if chunk.is_some() => {
            let (at, _, len) = chunk.unwrap();
            let new_len = if rng.below(2) == 0 {
                bytes.remove(pos);
                len - 1
            } else {
                bytes.insert(pos + rng.below(2), [0, 0x80, rng.next() as u8][rng.below(3)]);
                len + 1
            };
            bytes[at..at + 4].copy_from_slice(&(new_len as u32).to_le_bytes());
        }
        6 => bytes.truncate(pos),
        _ => bytes[pos] = bytes[rng.below(bytes.len())],
    }
}

/// Every reader on `bytes`: the decoder's and the model's outcomes must be equal,
/// and the model's streaming path (validator, inspect) must agree with them.
fn check(bytes: &[u8]) -> Outcome {
    let a = via_decoder(bytes);
    let b = via_model(bytes);
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    let show = |o: &Outcome| match o {
        Ok(v) => format!("accepted ({} values)", v.len()),
        Err((c, at)) => format!("{c} at {at}"),
    };
    assert!(a == b, "readers disagree: decoder {}, model {}; input {hex}", show(&a), show(&b));
    let report = sibap::validator::validate_with(bytes, &Limits::default());
    assert!(!report.issues.iter().any(|i| i.code == "E_READERS_DISAGREE"), "the validator's readers disagree: {:?}; input {hex}", report.issues);
    // (Compared on the stream's outcomes only: `inspect` puts its own framing pass's
    // errors first, e.g. BAD_SIGNATURE at 0 for a 7-byte prefix of the signature,
    // where spec 3.1 says TRUNCATED at 7.)
    if matches!(a, Ok(_) | Err((ErrorCode::BadStream, _))) {
        let inspected = sibap::inspect::inspect(bytes).error.map(|e| (e.code, e.offset));
        assert_eq!(inspected, a.as_ref().err().copied(), "inspect (the model read segment by segment); input {hex}");
    }
    a
}

#[test]
fn mode3_conformance_vectors() {
    use sibap::conformance::{ExpectEntry, Manifest};
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("conformance");
    let manifest: Manifest = serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    let mut seen = 0;
    for v in manifest.vectors.iter().filter(|v| v.name.contains("pfx")) {
        let bytes = std::fs::read(dir.join(&v.file)).unwrap();
        let want = match &v.expect {
            ExpectEntry::Decode { output, .. } => {
                Ok(std::fs::read(dir.join(output)).unwrap().chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect())
            }
            ExpectEntry::Reject { error, offset, .. } => Err((ErrorCode::from_name(error).unwrap(), *offset)),
        };
        assert!(check(&bytes) == want, "{}: the readers agree, but not with the manifest", v.name);
        seen += 1;
    }
    assert!(seen >= 30, "{seen} mode-3 vectors");
}

#[test]
fn written_files_agree() {
    let mut rng = Rng(0x5EED_0003_1404_0001);
    let mut prefix_segments = 0;
    for i in 0..300 {
        let file = random_file(&mut rng, i == 0);
        let bytes = file.write().unwrap_or_else(|e| panic!("the writer rejects a valid model: {e}"));
        let want = bits(&file.frames());
        assert_eq!(check(&bytes), Ok(want.clone()), "file {i}");
        let mode2 = as_mode2(&file).write().unwrap();
        assert_eq!(via_decoder(&mode2), Ok(want), "file {i}: mode 2 and mode 3 decode alike");
        let read = SibFile::read(&bytes, &Limits::default()).unwrap();
        assert_eq!(read.segments, file.segments, "file {i}: the model reads back what was written");
        prefix_segments += file.segments.iter().filter(|s| matches!(s.body, SegmentBody::Predictive { coder: ResidualCoder::Prefix, .. })).count();
    }
    assert!(prefix_segments > 400, "{prefix_segments}");
}

#[test]
fn mutated_files_agree() {
    let mut rng = Rng(0x5EED_0003_1404_0002);
    let (mut total, mut accepted) = (0u32, 0u32);
    let mut codes: std::collections::BTreeMap<String, u32> = Default::default();
    for i in 0..250 {
        let file = random_file(&mut rng, i == 0);
        let bytes = file.write().unwrap();
        let per_file = if i == 0 { 4 } else { 16 };
        for _ in 0..per_file {
            let mut m = bytes.clone();
            for _ in 0..1 + rng.below(2) {
                if m.is_empty() {
                    break;
                }
                mutate(&mut rng, &mut m, &file.header);
            }
            fix_crcs(&mut m);
            total += 1;
            match check(&m) {
                Ok(_) => accepted += 1,
                Err((c, _)) => *codes.entry(c.name().to_string()).or_default() += 1,
            }
        }
    }
    println!("mode 3 mutated: {total} files, both accept {accepted}, both reject {codes:?}");
    assert!(accepted > 100, "{accepted}");
    assert!(codes.get("BAD_STREAM").copied().unwrap_or(0) > 1000, "{codes:?}");
}
