//! The pull-style streaming API (`StreamDecoder::update`): for every conformance
//! vector and for every split of the input into pieces of 1, 7 and 4096 bytes it
//! gives the events of the push API (`feed`) and the result of whole-buffer
//! `decode`: the same frames bit for bit for a valid file, the same code and offset
//! for an invalid one. A caller can stop at any frame.

use std::path::PathBuf;

use arbitrary::Unstructured;
use sibap::{decode, DecoderOptions, ErrorCode, Event, FileHeader, Progress, Recovery, Skeleton, StreamDecoder};

/// One event, owned, frame values as bit patterns.
#[derive(Clone, Debug, PartialEq)]
enum Logged {
    Header(FileHeader),
    Skeleton(Skeleton, Vec<u8>),
    Frame(u32, Vec<u32>),
    Lost(u32, u32),
    Skipped([u8; 4], u64, u32),
    End,
}

fn logged(event: Event<'_>) -> Logged {
    match event {
        Event::Header(h) => Logged::Header(h.clone()),
        Event::Skeleton(s, levels) => Logged::Skeleton(s.clone(), levels.to_vec()),
        Event::Frame { index, values } => Logged::Frame(index, values.iter().map(|v| v.to_bits()).collect()),
        Event::Lost { first_frame, count } => Logged::Lost(first_frame, count),
        Event::Skipped { chunk_type, offset, length } => Logged::Skipped(chunk_type, offset, length),
        Event::End => Logged::End,
        other => panic!("an event kind this test does not know: {other:?}"),
    }
}

type End = Result<(), (ErrorCode, u64)>;

/// Drive `update` over `bytes` cut into pieces of `piece` bytes, as a caller with a
/// small read buffer would: each piece is offered until it is consumed.
fn pull_log(bytes: &[u8], piece: usize, opts: DecoderOptions) -> (Vec<Logged>, End) {
    let mut dec = StreamDecoder::new(opts);
    let mut log = Vec::new();
    for chunk in bytes.chunks(piece) {
        let mut input = chunk;
        loop {
            match dec.update(input) {
                Err(e) => {
                    // A failed decoder stays failed, with the same error.
                    assert_eq!(dec.update(&[]).map(|_| ()).unwrap_err(), e);
                    assert_eq!(dec.finish().unwrap_err(), e);
                    return (log, Err((e.code, e.offset)));
                }
                Ok((used, progress)) => {
                    assert!(used <= input.len());
                    input = &input[used..];
                    match progress {
                        Progress::NeedMore => {
                            assert!(input.is_empty(), "NeedMore with {} bytes unconsumed", input.len());
                            break;
                        }
                        Progress::Event(e) => log.push(logged(e)),
                    }
                }
            }
        }
    }
    (log, dec.finish().map_err(|e| (e.code, e.offset)))
}

/// The push API over the same pieces.
fn feed_log(bytes: &[u8], piece: usize, opts: DecoderOptions) -> (Vec<Logged>, End) {
    let mut dec = StreamDecoder::new(opts);
    let mut log = Vec::new();
    for chunk in bytes.chunks(piece) {
        if let Err(e) = dec.feed(chunk, &mut |e| log.push(logged(e))) {
            return (log, Err((e.code, e.offset)));
        }
    }
    (log, dec.finish().map_err(|e| (e.code, e.offset)))
}

/// The frames of a log, checking they come in order.
fn frames_of(log: &[Logged]) -> Vec<u32> {
    let mut out = Vec::new();
    let mut next = 0;
    for e in log {
        if let Logged::Frame(index, values) = e {
            assert_eq!(*index, next, "frames in order");
            next += 1;
            out.extend_from_slice(values);
        }
    }
    out
}

fn vectors() -> Vec<(String, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("conformance/vectors");
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "sib"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).expect("vector")))
        .collect();
    out.sort();
    out
}

#[test]
fn update_matches_feed_and_decode_on_every_conformance_vector() {
    let vectors = vectors();
    assert!(vectors.len() >= 200, "only {} vectors found", vectors.len());
    let opts = DecoderOptions::default();
    let (mut valid, mut invalid) = (0, 0);
    for (name, bytes) in &vectors {
        let whole = decode(bytes, opts);
        for piece in [1, 7, 4096] {
            let (log, end) = pull_log(bytes, piece, opts);
            let (push, push_end) = feed_log(bytes, piece, opts);
            assert_eq!(end, push_end, "{name}, pieces of {piece}: update and feed end differently");
            assert!(log == push, "{name}, pieces of {piece}: update and feed report different events");
            match &whole {
                Ok(d) => {
                    assert_eq!(end, Ok(()), "{name}, pieces of {piece}");
                    let want: Vec<u32> = d.frames.iter().map(|v| v.to_bits()).collect();
                    assert!(frames_of(&log) == want, "{name}, pieces of {piece}: frames differ from decode");
                    assert_eq!(log.first(), Some(&Logged::Header(d.header.clone())), "{name}");
                    assert_eq!(log.last(), Some(&Logged::End), "{name}");
                }
                Err(e) => assert_eq!(end, Err((e.code, e.offset)), "{name}, pieces of {piece}: {e}"),
            }
        }
        if whole.is_ok() {
            valid += 1;
        } else {
            invalid += 1;
        }
    }
    assert!(valid > 0 && invalid > 0, "{valid} valid, {invalid} invalid");
}

/// Random files (valid, and with CRC-correct damage) in recovery mode, where lost
/// ranges and skipped chunks occur: `update` and `feed` agree for several splits.
#[test]
fn update_matches_feed_in_recovery_mode() {
    let opts = DecoderOptions::default().with_recovery(Recovery::ResumeAtAnchor);
    let (mut checked, mut with_loss) = (0, 0);
    for seed in 0..200u64 {
        let noise: Vec<u8> = (0..4096u64).map(|i| (seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(i * 0x2545_F491) >> 29) as u8).collect();
        let Ok(file) = sibap_fuzzing::synth::arbitrary_file(&mut Unstructured::new(&noise)) else { continue };
        let mut bytes = file.to_bytes_unchecked();
        // Flip a byte in the middle: a damaged chunk (CRC), which recovery skips.
        if seed % 2 == 1 && bytes.len() > 80 {
            let at = 60 + (seed as usize * 31) % (bytes.len() - 70);
            bytes[at] ^= 0x55;
        }
        for piece in [1, 5, 64, bytes.len().max(1)] {
            let (log, end) = pull_log(&bytes, piece, opts);
            let (push, push_end) = feed_log(&bytes, piece, opts);
            assert_eq!(end, push_end, "seed {seed}, pieces of {piece}");
            assert!(log == push, "seed {seed}, pieces of {piece}: events differ");
            if piece == 1 && log.iter().any(|e| matches!(e, Logged::Lost(..))) {
                with_loss += 1;
            }
        }
        checked += 1;
    }
    assert!(checked > 50, "only {checked} files built");
    assert!(with_loss > 5, "only {with_loss} files lost frames");
}

/// A caller stops at a frame of the middle of a segment: it has what it asked for,
/// having consumed the input only up to the end of that segment's chunk.
#[test]
fn a_caller_can_stop_at_any_frame() {
    let (name, bytes) = vectors()
        .into_iter()
        .find(|(n, b)| n.starts_with("v-") && decode(b, DecoderOptions::default()).is_ok_and(|d| d.header.frame_count > 8))
        .expect("a valid vector with frames");
    let whole = decode(&bytes, DecoderOptions::default()).unwrap();
    let m = whole.header.source_dofs as usize;
    for stop in [0u32, 1, 3, whole.header.frame_count - 1] {
        let mut dec = StreamDecoder::new(DecoderOptions::default());
        let mut input = &bytes[..];
        let got = loop {
            let (used, progress) = dec.update(input).unwrap();
            input = &input[used..];
            match progress {
                Progress::Event(Event::Frame { index, values }) if index == stop => break values.to_vec(),
                Progress::Event(_) => {}
                Progress::NeedMore => panic!("{name}: the whole file was offered"),
            }
        };
        let want = &whole.frames[stop as usize * m..(stop as usize + 1) * m];
        assert_eq!(got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), "{name} frame {stop}");
        // Stopping is dropping; the end of input before DONE is TRUNCATED.
        assert_eq!(dec.finish().unwrap_err().code, ErrorCode::Truncated);
    }
}

/// `feed` after `update` (and the reverse) on one decoder gives the same events as
/// either alone.
#[test]
fn update_and_feed_can_be_mixed() {
    for (name, bytes) in vectors().iter().step_by(7) {
        let opts = DecoderOptions::default();
        let (want, want_end) = feed_log(bytes, bytes.len().max(1), opts);
        let mut dec = StreamDecoder::new(opts);
        let mut log = Vec::new();
        let mut input = &bytes[..];
        let mut end = Ok(());
        // Three units pulled, then the rest pushed in pieces of 3.
        for _ in 0..3 {
            match dec.update(input) {
                Ok((used, p)) => {
                    input = &input[used..];
                    if let Progress::Event(e) = p {
                        log.push(logged(e));
                    }
                }
                Err(e) => {
                    end = Err((e.code, e.offset));
                    break;
                }
            }
        }
        if end.is_ok() {
            for piece in input.chunks(3) {
                if let Err(e) = dec.feed(piece, &mut |e| log.push(logged(e))) {
                    end = Err((e.code, e.offset));
                    break;
                }
            }
        }
        if end.is_ok() {
            end = dec.finish().map_err(|e| (e.code, e.offset));
        }
        assert_eq!(end, want_end, "{name}");
        assert!(log == want, "{name}: events differ");
    }
}

// ---------------------------------------------------------------------------------
// Memory: at most one chunk plus the pose (spec 7.2)

mod heap {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static LIVE: Cell<i64> = const { Cell::new(0) };
        static PEAK: Cell<i64> = const { Cell::new(0) };
    }

    fn note(delta: i64) {
        let _ = LIVE.try_with(|live| {
            let v = live.get() + delta;
            live.set(v);
            let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
        });
    }

    /// Counts this thread's live heap bytes (tests run on several threads).
    pub struct Counting;

    // SAFETY: every call is forwarded to `System` unchanged; only counters change.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let p = unsafe { System.alloc(layout) };
            if !p.is_null() {
                note(layout.size() as i64);
            }
            p
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) };
            note(-(layout.size() as i64));
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            let p = unsafe { System.realloc(ptr, layout, new_size) };
            if !p.is_null() {
                note(new_size as i64 - layout.size() as i64);
            }
            p
        }
    }

    /// Peak live heap bytes of this thread during `f`, above the level at its start.
    pub fn peak<R>(f: impl FnOnce() -> R) -> (R, u64) {
        let base = LIVE.with(|l| l.get());
        PEAK.with(|p| p.set(base));
        let r = f();
        (r, (PEAK.with(|p| p.get()) - base).max(0) as u64)
    }
}

#[global_allocator]
static ALLOCATOR: heap::Counting = heap::Counting;

/// One segment of 4000 rows of 8 DOFs (a 32 KB chunk, 128 KB of frames), dense or
/// sparse, written as a third-party encoder would.
fn long_segment_file(sparse: bool) -> Vec<u8> {
    use sibap::{FrameRate, Profile, Segment, SegmentBody, SibFile};
    let (m, rows) = (8usize, 4000usize);
    let header = FileHeader {
        version_minor: 0,
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: rows as u32 + 1,
        source_dofs: m as u16,
        fdf: 0,
        segment_frames: rows as u16,
        column_order: (0..m as u16).collect(),
        initial_pose: vec![0.0; m],
    };
    let indices: Vec<u16> = (0..rows * m).map(|i| (i * 7 % 16) as u16).collect();
    let body = if sparse {
        // Every other row holds every column, the rest none.
        let masks: Vec<u8> = (0..rows).map(|r| if r % 2 == 0 { 0xFF } else { 0 }).collect();
        let indices = indices[..rows / 2 * m].to_vec();
        SegmentBody::Sparse { masks, floats: vec![], indices }
    } else {
        SegmentBody::Dense { floats: vec![], indices }
    };
    let table: Vec<f32> = (0..16).map(|i| (i as f32 - 7.5) / 64.0).collect();
    let segment = Segment { first_frame: 1, rows: rows as u16, anchor: None, table, body };
    SibFile { header, skeleton: None, segments: vec![segment], ancillary: vec![] }.write().expect("a valid file")
}

#[test]
fn update_holds_at_most_one_chunk_plus_the_pose() {
    for sparse in [false, true] {
        let bytes = long_segment_file(sparse);
        let chunk = bytes.len() - 8 - (12 + 24 + 1 + 16 + 32) - 12; // the SEGM chunk, framing included
        let want = decode(&bytes, DecoderOptions::default()).unwrap();
        let (frames, peak) = heap::peak(|| {
            let mut dec = StreamDecoder::new(DecoderOptions::default());
            let (mut frames, mut sum) = (0u32, 0f64);
            for piece in bytes.chunks(4096) {
                let mut input = piece;
                loop {
                    let (used, progress) = dec.update(input).unwrap();
                    input = &input[used..];
                    match progress {
                        Progress::NeedMore => break,
                        Progress::Event(Event::Frame { values, .. }) => {
                            frames += 1;
                            sum += values.iter().map(|&v| v as f64).sum::<f64>();
                        }
                        Progress::Event(_) => {}
                    }
                }
            }
            dec.finish().unwrap();
            (frames, sum)
        });
        assert_eq!(frames.0, want.header.frame_count);
        assert_eq!(frames.1, want.frames.iter().map(|&v| v as f64).sum::<f64>());
        // The chunk, the pose, the header, the table scratch: far below the 128 KB of frames.
        let bound = chunk as u64 + 4096;
        assert!(peak <= bound, "sparse {sparse}: peak heap {peak} bytes, bound {bound} (chunk {chunk})");
        // The push API under the same split.
        let (n, peak) = heap::peak(|| {
            let mut dec = StreamDecoder::new(DecoderOptions::default());
            let mut n = 0u32;
            for piece in bytes.chunks(4096) {
                dec.feed(piece, &mut |e| n += matches!(e, Event::Frame { .. }) as u32).unwrap();
            }
            dec.finish().unwrap();
            n
        });
        assert_eq!(n, want.header.frame_count);
        assert!(peak <= bound, "sparse {sparse}, feed: peak heap {peak} bytes, bound {bound} (chunk {chunk})");
    }
}
