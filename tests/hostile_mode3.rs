//! Mode-3 (prefix-coded predictive, SIB 1.4) segments past the decoder's residual
//! cache, and hostile mode-3 files: what spec 5.4.4 and 7.2 promise, asserted against
//! the model reader and as peak heap.
//!
//! A mode-3 stream is column-major, so a decoder that outputs row by row either keeps
//! every residual or, as the reference does past `RESIDUAL_CACHE_BYTES`, records each
//! column's position at the cache's end during the checking pass and decodes the rest
//! again with one cursor per column. These tests drive every path that cursor state
//! takes: whole-buffer decode, `decode_into`, push streaming in pieces, pull streaming
//! (one row per call), and the overflow dry run (which must not move the cursors).

use sibap::predictive::{ColumnCoding, Predictor, ResidualCoder, RESIDUAL_CACHE_BYTES};
use sibap::{
    decode, decode_into, validator::validate, DecoderOptions, ErrorCode, Event, FileHeader, FrameRate, Limits, Profile, Progress, Segment, SegmentBody,
    SibFile, StreamDecoder,
};

#[global_allocator]
static ALLOC: sibap_testkit::heap::Counting = sibap_testkit::heap::Counting;

use sibap_testkit::heap::{peak_of, SERIAL};

fn xorshift(mut seed: u64) -> impl FnMut() -> u64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    }
}

/// A two-segment mode-3 file whose segments overflow the residual cache.
fn two_pass_file(float_scale: f32) -> Vec<u8> {
    let rows = 5000;
    assert!(4 * rows * 64 > RESIDUAL_CACHE_BYTES, "the segment must overflow the cache");
    mode3_file(rows, float_scale, ResidualCoder::Prefix)
}

/// A two-segment mode-3 file of `rows` rows per segment: `c = m − F` predicted
/// columns on varied models (some 0) and all three predictors, residuals with runs of
/// zeros of every length and escapes, `F` float columns whose values are
/// `float_scale` times small integers. The second segment is anchored. (`coder`
/// Rans: the same residuals in mode 2.)
fn mode3_file(rows: usize, float_scale: f32, coder: ResidualCoder) -> Vec<u8> {
    let (m, f) = (66usize, 2usize);
    let c = m - f;
    let columns: Vec<ColumnCoding> = (0..c)
        .map(|j| ColumnCoding {
            step_code: 100 + (j % 50) as u8,
            predictor: Predictor::ALL[j % 3],
            model: if j % 7 == 3 { 0 } else { 1 + (j * 37 % 240) as u8 },
        })
        .collect();
    let mut next = xorshift(0x9E37_79B9_7F4A_7C15);
    let mut residuals = vec![0i32; rows * c];
    for j in (0..c).filter(|&j| columns[j].model != 0) {
        let mut t = 0;
        while t < rows {
            // A run of zeros (0..40 long), then one residual: small, or an escape.
            t += (next() % 41) as usize;
            if t < rows {
                let r = next();
                // Escapes past a byte, escapes within one (16..=200 either way), direct.
                residuals[t * c + j] = match r % 9 {
                    0 => ((r >> 8) % (1 << 20)) as i32 - (1 << 19),
                    1 => ((r >> 8) % 185) as i32 + 16,
                    2 => -(((r >> 8) % 185) as i32 + 16),
                    _ => (r >> 8) as i32 % 31 - 15,
                };
                t += 1;
            }
        }
    }
    // Alternating signs keep the float columns finite however large the scale.
    let floats: Vec<f32> = (0..rows * f).map(|i| if (i / f) % 2 == 0 { float_scale } else { -float_scale }).collect();
    let header = generic_header(f, rows, 1 + 2 * rows, (0..m as u16).rev().collect(), (0..m).map(|k| k as f32).collect());
    let seg = |first: u32, anchor: Option<Vec<f32>>| Segment {
        first_frame: first,
        rows: rows as u16,
        anchor,
        table: vec![],
        body: SegmentBody::Predictive { columns: columns.clone(), floats: floats.clone(), residuals: residuals.clone(), coder },
    };
    let file = SibFile { header, skeleton: None, segments: vec![seg(1, None), seg(1 + rows as u32, Some(vec![0.5; m]))], ancillary: vec![] };
    file.write().expect("valid")
}

/// A SIB 1.4 header of the generic profile at 30 fps, `index_bits` 8, pose not masked:
/// `M` and `m` are the column order's length, `COLUMNS_SORTED` set when it increases.
fn generic_header(fdf: usize, segment_frames: usize, frames: usize, column_order: Vec<u16>, initial_pose: Vec<f32>) -> FileHeader {
    FileHeader {
        version_minor: 4,
        profile: Profile::Generic,
        columns_sorted: column_order.windows(2).all(|w| w[0] < w[1]),
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: frames as u32,
        source_dofs: column_order.len() as u16,
        fdf: fdf as u16,
        segment_frames: segment_frames as u16,
        column_order,
        initial_pose,
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|v| v.to_bits()).collect()
}

/// Every frame the push API outputs, fed `piece` bytes at a time.
fn feed_frames(bytes: &[u8], piece: usize) -> Result<Vec<u32>, (ErrorCode, u64)> {
    let mut out = Vec::new();
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    for p in bytes.chunks(piece) {
        dec.feed(p, &mut |e| {
            if let Event::Frame { values, .. } = e {
                out.extend(values.iter().map(|v| v.to_bits()));
            }
        })
        .map_err(|e| (e.code, e.offset))?;
    }
    dec.finish().map_err(|e| (e.code, e.offset))?;
    Ok(out)
}

/// Every frame the pull API outputs (one row of a segment per call), fed `piece`
/// bytes at a time.
fn pull_frames(bytes: &[u8], piece: usize) -> Result<Vec<u32>, (ErrorCode, u64)> {
    let mut out = Vec::new();
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    for chunk in bytes.chunks(piece) {
        let mut input = chunk;
        loop {
            let (used, progress) = dec.update(input).map_err(|e| (e.code, e.offset))?;
            input = &input[used..];
            match progress {
                Progress::NeedMore => break,
                Progress::Event(Event::Frame { values, .. }) => out.extend(values.iter().map(|v| v.to_bits())),
                Progress::Event(_) => {}
            }
        }
    }
    dec.finish().map_err(|e| (e.code, e.offset))?;
    Ok(out)
}

/// Past the cache, every decoding path gives the model reader's frames bit for bit
/// (the model stores every residual and shares none of the reference's mode-3 code).
#[test]
fn segments_past_the_residual_cache_decode_exactly_on_every_path() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // 1.0: no overflow dry run; 1e35: rows × |float| passes 1e38, so the decoder
    // first runs each segment without output, and that run must not move the
    // column cursors the real run starts from.
    for scale in [1.0f32, 1.0e35] {
        let bytes = two_pass_file(scale);
        let want = bits(&SibFile::read(&bytes, &Limits::default()).unwrap().frames());
        let whole = bits(&decode(&bytes, DecoderOptions::default()).unwrap().frames);
        assert!(whole == want, "decode differs from the model reader (scale {scale})");
        let mut out = vec![0f32; want.len()];
        decode_into(&bytes, &mut out, DecoderOptions::default()).unwrap();
        assert!(bits(&out) == want, "decode_into differs (scale {scale})");
        for piece in [4096, 65536] {
            assert!(feed_frames(&bytes, piece).unwrap() == want, "feed in pieces of {piece} differs (scale {scale})");
            assert!(pull_frames(&bytes, piece).unwrap() == want, "update in pieces of {piece} differs (scale {scale})");
        }
        let report = validate(&bytes);
        assert!(report.valid, "{}", report.to_text("two-pass mode 3"));
    }
}

/// Segments whose residuals all fit the cache go through `decode_into`'s column-by-
/// column reconstruction (and, at 400 rows, the window tables; at 100 rows a model's
/// columns may be read one item at a time): every path gives the model reader's
/// frames bit for bit, with and without the overflow dry run. Mode 2 shares the
/// column-by-column path, so its segments are checked the same way.
#[test]
fn segments_in_the_cache_decode_exactly_on_every_path() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for (rows, coder) in [1, 5, 100, 400].into_iter().flat_map(|r| [(r, ResidualCoder::Prefix), (r, ResidualCoder::Rans)]) {
        for scale in [1.0f32, 1.0e35] {
            let bytes = mode3_file(rows, scale, coder);
            let want = bits(&SibFile::read(&bytes, &Limits::default()).unwrap().frames());
            let whole = bits(&decode(&bytes, DecoderOptions::default()).unwrap().frames);
            assert!(whole == want, "decode differs from the model reader ({rows} rows, scale {scale}, {coder:?})");
            let mut out = vec![0f32; want.len()];
            decode_into(&bytes, &mut out, DecoderOptions::default()).unwrap();
            assert!(bits(&out) == want, "decode_into differs ({rows} rows, scale {scale}, {coder:?})");
            assert!(feed_frames(&bytes, 4096).unwrap() == want, "feed differs ({rows} rows, scale {scale}, {coder:?})");
            assert!(pull_frames(&bytes, 4096).unwrap() == want, "update differs ({rows} rows, scale {scale}, {coder:?})");
        }
    }
}

/// The decoder reuses its residual cache from segment to segment without clearing it
/// (`check_prefix_stream`): a segment must read nothing the one before left there.
/// The first segment codes every column with large residuals; the second, shorter,
/// leaves some columns on model 0 (no residual at all) and others with long runs of
/// zeros, so that a row not written for it would show the first segment's values.
#[test]
fn a_segment_reads_nothing_of_the_residuals_the_one_before_left() {
    let (m, rows_a, rows_b) = (12usize, 300usize, 137usize);
    let column = |j: usize, model: u8| ColumnCoding { step_code: 100 + j as u8, predictor: Predictor::ALL[j % 3], model };
    let busy: Vec<ColumnCoding> = (0..m).map(|j| column(j, 200 + j as u8)).collect();
    let quiet: Vec<ColumnCoding> = (0..m).map(|j| column(j, if j % 2 == 0 { 0 } else { 1 + j as u8 })).collect();
    let mut next = xorshift(7);
    let busy_q: Vec<i32> = (0..rows_a * m).map(|_| (next() % 201) as i32 - 100).collect();
    // Quiet columns: a residual every 40 rows, zeros between; model-0 columns nothing.
    let quiet_q: Vec<i32> = (0..rows_b * m).map(|i| if (i % m) % 2 == 1 && (i / m) % 40 == 39 { 3 } else { 0 }).collect();
    for coder in [ResidualCoder::Prefix, ResidualCoder::Rans] {
        let header = generic_header(0, rows_a, 1 + rows_a + rows_b, (0..m as u16).collect(), vec![0.0; m]);
        let seg = |first: usize, rows: usize, columns: &[ColumnCoding], q: &[i32]| Segment {
            first_frame: first as u32,
            rows: rows as u16,
            anchor: None,
            table: vec![],
            body: SegmentBody::Predictive { columns: columns.to_vec(), floats: vec![], residuals: q.to_vec(), coder },
        };
        let file =
            SibFile { header, skeleton: None, segments: vec![seg(1, rows_a, &busy, &busy_q), seg(1 + rows_a, rows_b, &quiet, &quiet_q)], ancillary: vec![] };
        let bytes = file.write().expect("valid");
        let want = bits(&file.frames());
        let mut out = vec![0f32; want.len()];
        decode_into(&bytes, &mut out, DecoderOptions::default()).unwrap();
        assert!(bits(&out) == want, "decode_into reads the first segment's residuals ({coder:?})");
        assert!(bits(&decode(&bytes, DecoderOptions::default()).unwrap().frames) == want, "decode ({coder:?})");
        assert!(feed_frames(&bytes, 4096).unwrap() == want, "feed ({coder:?})");
    }
}

/// Hostile bits inside a cached segment's stream: after each of many bit flips
/// (CRC recomputed), `decode_into` (window tables, column-by-column reconstruction)
/// gives the model reader's frames, or fails with its code and offset.
#[test]
fn flipped_stream_bits_in_the_cache_read_as_the_model_reads_them() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let bytes = mode3_file(400, 1.0, ResidualCoder::Prefix);
    let first_segm = 8 + 12 + u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let len = u32::from_le_bytes(bytes[first_segm..first_segm + 4].try_into().unwrap()) as usize;
    // The stream is the payload's tail: flip bits in its last 3/4.
    let (from, to) = (first_segm + 8 + len / 4, first_segm + 8 + len);
    let mut next = xorshift(0x5DEE_CE66_D1CE_4E5B);
    let (mut failed, mut decoded) = (0, 0);
    for _ in 0..300 {
        let mut bad = bytes.clone();
        let at = from + (next() as usize) % (to - from);
        bad[at] ^= 1 << (next() % 8);
        let mut h = crc32fast::Hasher::new();
        h.update(&bad[first_segm + 4..first_segm + 8 + len]);
        bad[first_segm + 8 + len..first_segm + 12 + len].copy_from_slice(&h.finalize().to_le_bytes());
        let model = SibFile::read(&bad, &Limits::default()).map(|f| bits(&f.frames()));
        let mut out = vec![0f32; (1 + 2 * 400) * 66];
        let got = decode_into(&bad, &mut out, DecoderOptions::default());
        match (model, got) {
            (Ok(want), Ok(_)) => {
                assert!(bits(&out) == want, "flip at byte {at}: frames differ");
                decoded += 1;
            }
            (Err(e), Err(sibap::DecodeIntoError::File(g))) => {
                assert_eq!((g.code, g.offset), (e.code, e.offset), "flip at byte {at}");
                failed += 1;
            }
            (m, g) => panic!("flip at byte {at}: the model reader gives {:?}, decode_into {:?}", m.map(|_| ()), g.map(|_| ())),
        }
    }
    assert!(failed > 0 && decoded > 0, "both outcomes occur ({failed} failed, {decoded} decoded)");
}

/// A damaged stream past the cache fails with the same code and offset in every
/// reader, and no frame of the damaged segment is output.
#[test]
fn a_damaged_stream_past_the_cache_fails_alike_everywhere() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let bytes = two_pass_file(1.0);
    let first_segm = 8 + 12 + u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let len = u32::from_le_bytes(bytes[first_segm..first_segm + 4].try_into().unwrap()) as usize;
    // One byte added after the stream ([R-PFX-4]), and a stream cut short ([R-PFX-3]).
    for damage in 0..2 {
        let mut payload = bytes[first_segm + 8..first_segm + 8 + len].to_vec();
        let want_at = if damage == 0 {
            payload.push(0);
            (first_segm + 8 + len) as u64
        } else {
            payload.pop();
            (first_segm + 8 + len - 1) as u64
        };
        let mut bad = bytes[..first_segm].to_vec();
        bad.extend_from_slice(&(payload.len() as u32).to_le_bytes());
        bad.extend_from_slice(b"SEGM");
        bad.extend_from_slice(&payload);
        let mut h = crc32fast::Hasher::new();
        h.update(b"SEGM");
        h.update(&payload);
        bad.extend_from_slice(&h.finalize().to_le_bytes());
        bad.extend_from_slice(&bytes[first_segm + 12 + len..]);
        let a = decode(&bad, DecoderOptions::default()).unwrap_err();
        assert_eq!((a.code, a.offset), (ErrorCode::BadStream, want_at), "damage {damage}");
        let b = SibFile::read(&bad, &Limits::default()).unwrap_err();
        assert_eq!((a.code, a.offset), (b.code, b.offset));
        let frames = std::cell::Cell::new(0);
        let mut dec = StreamDecoder::new(DecoderOptions::default());
        let r = dec.feed(&bad, &mut |e| {
            if let Event::Frame { .. } = e {
                frames.set(frames.get() + 1)
            }
        });
        assert_eq!(r.unwrap_err().offset, a.offset);
        assert_eq!(frames.get(), 1, "no frame of the damaged segment is output");
        assert_eq!(pull_frames(&bad, 4096).unwrap_err(), (a.code, a.offset));
    }
}

/// The most residuals per input byte mode 3 allows: every column on the model whose
/// run-of-16 code is shortest, every residual 0, so a segment of `m = 1024` columns
/// × 65 535 rows codes 67 M residuals in a few hundred kB. Streaming holds one chunk
/// plus O(m) plus the residual cache, whatever the frame count; `validate` holds the
/// input plus a bound.
#[test]
fn hostile_runs_of_zeros_decode_within_the_streaming_bound() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let model = (1..=240u8).min_by_key(|&id| sibap::prefix::CODE_LENGTHS[id as usize - 1][74]).unwrap();
    let run16_bits = sibap::prefix::CODE_LENGTHS[model as usize - 1][74];
    let (m, rows, segments) = (1024usize, 65535usize, 2u32);
    let columns = vec![ColumnCoding { step_code: 128, predictor: Predictor::Slope, model }; m];
    let header = FileHeader {
        version_minor: 4,
        profile: Profile::Generic,
        columns_sorted: true,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: 1 + segments * rows as u32,
        source_dofs: m as u16,
        fdf: 0,
        segment_frames: rows as u16,
        column_order: (0..m as u16).collect(),
        initial_pose: (0..m).map(|k| k as f32 * 0.25).collect(),
    };
    let seg = |s: u32| Segment {
        first_frame: 1 + s * rows as u32,
        rows: rows as u16,
        anchor: None,
        table: vec![],
        body: SegmentBody::Predictive { columns: columns.clone(), floats: vec![], residuals: vec![0; rows * m], coder: ResidualCoder::Prefix },
    };
    let file = SibFile { header, skeleton: None, segments: (0..segments).map(seg).collect(), ancillary: vec![] };
    let bytes = file.write().expect("valid");
    drop(file);
    let chunk = bytes.len() / segments as usize;
    // Per column: its 3 parameter bytes and at most 4 codes of 15 bits for the
    // 15 rows past the last run of 16.
    assert!(chunk < (m * rows * run16_bits as usize).div_ceil(8 * 16) + 11 * m + 64, "the runs code 16 residuals in {run16_bits} bits");
    let mut frames = 0u32;
    let (peak, r) = peak_of(|| {
        let mut dec = StreamDecoder::new(DecoderOptions::default());
        let r = dec.feed(&bytes, &mut |e| {
            if let Event::Frame { .. } = e {
                frames += 1
            }
        });
        r.and_then(|_| dec.finish())
    });
    r.expect("the hostile file is valid");
    assert_eq!(frames, 1 + segments * rows as u32);
    // The decoder holds the input it was fed (one copy of what it has not used),
    // the pose and per-column state, the 1 MiB residual cache and the prefix codes.
    let bound = bytes.len() + 64 * m + RESIDUAL_CACHE_BYTES + sibap::prefix::CODE_SET_BYTES as usize + (256 << 10);
    assert!(peak <= bound, "streaming peak {peak} B over {bound} B for {} B of input", bytes.len());
    let (peak, report) = peak_of(|| validate(&bytes));
    assert!(report.valid, "{}", report.to_text("hostile mode 3"));
    let bound = 2 * bytes.len() + 64 * m + RESIDUAL_CACHE_BYTES + 2 * sibap::prefix::CODE_SET_BYTES as usize + (1 << 20);
    assert!(peak <= bound, "validate peak {peak} B over {bound} B for {} B of input", bytes.len());
}
