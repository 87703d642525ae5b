//! Every vector of the suite through every entry point of the reference decoder and
//! validator. A valid vector must give its expected output bit for bit everywhere; an
//! invalid one its expected code, offset and frames-before-error everywhere; and the
//! validator's full report (codes, severities, offsets, summary) must match the
//! committed snapshot. This is the test command of the mutation run
//! (`conformance/README.md`, "Mutation score").

// The recovered frames are a list of ranges, which for one damaged segment holds one.
#![allow(clippy::single_range_in_vec_init)]

use sibap::conformance::{self as conf, ExpectEntry};
use sibap::validator::Severity;
use sibap::{decode, decode_into, DecodeIntoError, DecoderOptions, ErrorCode, Event, Limits, Progress, SibFile, StreamDecoder};
use sibap_suite_check::{manifest, read};

/// What a decoder reported, in order, with the data copied out.
#[derive(Debug, PartialEq)]
enum Logged {
    Header(u32, u16),
    Skeleton(String, Vec<u8>),
    Frame(u32, Vec<u32>),
    Skipped([u8; 4], u64, u32),
    Lost(u32, u32),
    End,
}

fn logged(e: Event<'_>) -> Logged {
    match e {
        Event::Header(h) => Logged::Header(h.frame_count, h.source_dofs),
        Event::Skeleton(s, levels) => Logged::Skeleton(format!("{s:?}"), levels.to_vec()),
        Event::Frame { index, values } => Logged::Frame(index, values.iter().map(|v| v.to_bits()).collect()),
        Event::Skipped { chunk_type, offset, length } => Logged::Skipped(chunk_type, offset, length),
        Event::Lost { first_frame, count } => Logged::Lost(first_frame, count),
        Event::End => Logged::End,
        _ => panic!("an event this test does not know: {e:?}"),
    }
}

type End = Result<(), (ErrorCode, u64)>;

fn push(bytes: &[u8], piece: usize) -> (Vec<Logged>, End) {
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    let mut log = Vec::new();
    for chunk in bytes.chunks(piece.max(1)) {
        if let Err(e) = dec.feed(chunk, &mut |e| log.push(logged(e))) {
            assert!(!dec.is_done(), "a failed decoder is not done");
            // A failed decoder stays failed, with the same error.
            assert_eq!(dec.feed(&[], &mut |_| {}).unwrap_err(), e, "feed after the failure");
            assert_eq!(dec.finish().unwrap_err(), e, "finish after the failure");
            return (log, Err((e.code, e.offset)));
        }
        // The header is known from the Header event on, until DONE ends the body.
        let header_seen = log.iter().any(|l| matches!(l, Logged::Header(..)));
        assert_eq!(dec.header().is_some(), header_seen && !dec.is_done(), "header() after the Header event");
        if let (Some(h), Some(Logged::Header(n, m))) = (dec.header(), log.first()) {
            assert_eq!((h.frame_count, h.source_dofs), (*n, *m), "header() is the file's");
        }
    }
    let end = dec.finish().map_err(|e| (e.code, e.offset));
    assert_eq!(dec.is_done(), end.is_ok(), "is_done() after finish");
    (log, end)
}

fn pull(bytes: &[u8], piece: usize) -> (Vec<Logged>, End) {
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    let mut log = Vec::new();
    for chunk in bytes.chunks(piece.max(1)) {
        let mut input = chunk;
        loop {
            match dec.update(input) {
                Err(e) => return (log, Err((e.code, e.offset))),
                Ok((used, progress)) => {
                    input = &input[used..];
                    match progress {
                        Progress::NeedMore => break,
                        Progress::Event(e) => log.push(logged(e)),
                    }
                }
            }
        }
    }
    (log, dec.finish().map_err(|e| (e.code, e.offset)))
}

/// The frames of a log, as the whole-file decoder lays them out.
fn frames_of(log: &[Logged]) -> Vec<u32> {
    log.iter()
        .filter_map(|l| match l {
            Logged::Frame(_, v) => Some(v.clone()),
            _ => None,
        })
        .flatten()
        .collect()
}

fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn expected_bits(bytes: &[u8]) -> Vec<u32> {
    bytes.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect()
}

#[test]
fn the_runner_passes_the_reference_on_every_vector() {
    let m = manifest();
    assert!(m.vectors.len() >= 297, "{} vectors", m.vectors.len());
    for e in &m.vectors {
        let bytes = read(&e.file);
        let (out, skel_ignored) = match &e.expect {
            ExpectEntry::Decode { output, .. } => (Some(read(output)), None),
            ExpectEntry::Reject { skel_ignored_output, .. } => (None, skel_ignored_output.as_deref().map(read)),
        };
        let r = conf::judge(e, out.as_deref(), skel_ignored.as_deref(), &conf::reference_outcome(&bytes));
        assert!(r.pass, "{}: {} (got {})", e.name, r.detail, r.got);
    }
}

#[test]
fn every_entry_point_gives_the_expected_result() {
    for e in manifest().vectors {
        let name = &e.name;
        let bytes = read(&e.file);
        if sibap::compact::is_compact(&bytes) {
            compact_entry_points(&e, &bytes);
            continue;
        }
        let whole = decode(&bytes, DecoderOptions::default());
        let model = SibFile::read(&bytes, &Limits::default());
        let logs: Vec<(String, (Vec<Logged>, End))> = [1, 7, 64, bytes.len()]
            .into_iter()
            .map(|p| (format!("push in pieces of {p}"), push(&bytes, p)))
            .chain([1, 13, bytes.len()].into_iter().map(|p| (format!("pull in pieces of {p}"), pull(&bytes, p))))
            .collect();
        match &e.expect {
            ExpectEntry::Decode { output, frames, dofs, .. } => {
                let want = expected_bits(&read(output));
                let d = whole.unwrap_or_else(|err| panic!("{name}: decode rejects a valid vector: {err}"));
                assert!(bits(&d.frames) == want, "{name}: decode output differs");
                assert_eq!((d.header.frame_count, d.header.source_dofs), (*frames, *dofs), "{name}: header");
                assert!(d.lost.is_empty() && d.stopped_by.is_none(), "{name}: strict decode reports loss");
                let model = model.unwrap_or_else(|err| panic!("{name}: the model reader rejects a valid vector: {err}"));
                assert!(bits(&model.frames()) == want, "{name}: the model reader's frames differ");
                assert_eq!(d.skeleton, model.skeleton, "{name}: the two readers' skeletons differ");
                let mut buf = vec![0f32; want.len()];
                let h = decode_into(&bytes, &mut buf, DecoderOptions::default()).unwrap_or_else(|err| panic!("{name}: decode_into: {err}"));
                assert!(bits(&buf) == want, "{name}: decode_into output differs");
                assert!(h.header == d.header && h.lost.is_empty() && h.stopped_by.is_none(), "{name}: decode_into header or loss");
                let mut short = vec![0f32; want.len() + 1];
                match decode_into(&bytes, &mut short, DecoderOptions::default()) {
                    Err(e @ DecodeIntoError::OutputSize { needed, got }) if needed == want.len() && got == want.len() + 1 => {
                        let text = e.to_string();
                        assert!(text.contains(&needed.to_string()) && text.contains(&got.to_string()), "{name}: {text}");
                        assert!(std::error::Error::source(&e).is_none());
                    }
                    other => panic!("{name}: decode_into with a buffer one value too long: {other:?}"),
                }
                let (reference_log, _) = &logs[0].1;
                for (how, (log, end)) in &logs {
                    assert_eq!(*end, Ok(()), "{name}: {how}");
                    assert!(frames_of(log) == want, "{name}: {how}: frames differ");
                    assert_eq!(log, reference_log, "{name}: {how}: events differ from one-byte pieces");
                    assert_eq!(log.last(), Some(&Logged::End), "{name}: {how}: no End event");
                    assert_eq!(log.first(), Some(&Logged::Header(*frames, *dofs)), "{name}: {how}: Header first");
                    let skel = log.iter().find_map(|l| if let Logged::Skeleton(s, levels) = l { Some((s.clone(), levels.clone())) } else { None });
                    assert_eq!(skel, d.skeleton.as_ref().map(|(s, l)| (format!("{s:?}"), l.clone())), "{name}: {how}: skeleton event");
                    let indices: Vec<u32> = log.iter().filter_map(|l| if let Logged::Frame(i, _) = l { Some(*i) } else { None }).collect();
                    assert!(indices.iter().copied().eq(0..*frames), "{name}: {how}: frame indices");
                }
            }
            ExpectEntry::Reject { error, offset, frames_before_error, .. } => {
                let want = (ErrorCode::from_name(error).expect("a known code"), *offset);
                assert_eq!(whole.as_ref().err().map(|x| (x.code, x.offset)), Some(want), "{name}: decode");
                assert_eq!(model.as_ref().err().map(|x| (x.code, x.offset)), Some(want), "{name}: the model reader");
                for (how, (log, end)) in &logs {
                    assert_eq!(*end, Err(want), "{name}: {how}");
                    let frames = log.iter().filter(|l| matches!(l, Logged::Frame(..))).count() as u32;
                    assert_eq!(frames, *frames_before_error, "{name}: {how}: frames output before the error");
                }
                let needed = sibap::read_header(&bytes, &Limits::default()).map(|h| h.frame_count as usize * h.source_dofs as usize);
                let mut buf = vec![0f32; needed.as_ref().copied().unwrap_or(0)];
                match decode_into(&bytes, &mut buf, DecoderOptions::default()) {
                    Err(e @ DecodeIntoError::File(_)) => {
                        let DecodeIntoError::File(x) = &e else { unreachable!() };
                        assert_eq!((x.code, x.offset), want, "{name}: decode_into");
                        // Its text and source are the file error's.
                        assert_eq!(e.to_string(), x.to_string(), "{name}: decode_into error text");
                        assert_eq!(std::error::Error::source(&e).map(|s| s.to_string()), Some(x.to_string()), "{name}: source");
                    }
                    other => panic!("{name}: decode_into: {other:?}"),
                }
            }
        }
    }
}

/// A compact vector (spec 14) through the compact entry points: whole, push (frames
/// before an error counted), the model's own compact reader, the header alone.
fn compact_entry_points(e: &sibap::conformance::Entry, bytes: &[u8]) {
    use sibap::compact;
    let name = &e.name;
    assert!(e.is_compact(), "{name}: a compact file whose manifest entry does not say so");
    let whole = compact::decode(bytes, DecoderOptions::default());
    let model = SibFile::read_compact(bytes, &Limits::default());
    let mut log = Vec::new();
    let end = compact::decode_events(bytes, DecoderOptions::default(), &mut |ev| log.push(logged(ev))).map_err(|x| (x.code, x.offset));
    let any = sibap::decode_any(bytes, DecoderOptions::default());
    match &e.expect {
        ExpectEntry::Decode { output, frames, dofs, .. } => {
            let want = expected_bits(&read(output));
            let d = whole.unwrap_or_else(|err| panic!("{name}: compact::decode rejects a valid vector: {err}"));
            assert!(bits(&d.frames) == want, "{name}: compact::decode output differs");
            assert_eq!((d.header.frame_count, d.header.source_dofs), (*frames, *dofs), "{name}: header");
            let model = model.unwrap_or_else(|err| panic!("{name}: SibFile::read_compact rejects a valid vector: {err}"));
            assert!(bits(&model.frames()) == want && model.header == d.header, "{name}: the model's compact reader differs");
            assert_eq!(end, Ok(()), "{name}: decode_events");
            assert!(frames_of(&log) == want, "{name}: decode_events frames differ");
            assert_eq!((log.first(), log.last()), (Some(&Logged::Header(*frames, *dofs)), Some(&Logged::End)), "{name}: events");
            assert_eq!(any.map(|a| bits(&a.frames)).ok(), Some(want), "{name}: decode_any");
            assert_eq!(sibap::read_header_any(bytes, &Limits::default()).ok().as_ref(), Some(&d.header), "{name}: read_header_any");
        }
        ExpectEntry::Reject { error, offset, frames_before_error, .. } => {
            let want = (ErrorCode::from_name(error).expect("a known code"), *offset);
            assert_eq!(whole.as_ref().err().map(|x| (x.code, x.offset)), Some(want), "{name}: compact::decode");
            assert_eq!(model.as_ref().err().map(|x| (x.code, x.offset)), Some(want), "{name}: SibFile::read_compact");
            assert_eq!(any.as_ref().err().map(|x| (x.code, x.offset)), Some(want), "{name}: decode_any");
            assert_eq!(end, Err(want), "{name}: decode_events");
            let frames = log.iter().filter(|l| matches!(l, Logged::Frame(..))).count() as u32;
            assert_eq!(frames, *frames_before_error, "{name}: decode_events: frames output before the error");
        }
    }
}

#[test]
fn the_validator_agrees_with_every_vector() {
    for e in manifest().vectors {
        let r = sibap::validator::validate(&read(&e.file));
        let errors: Vec<_> = r.issues.iter().filter(|i| i.severity == Severity::Error).collect();
        assert_eq!(r.errors, errors.len(), "{}: error count", e.name);
        assert_eq!(r.warnings, r.issues.iter().filter(|i| i.severity == Severity::Warning).count(), "{}: warning count", e.name);
        assert_eq!(r.infos, r.issues.iter().filter(|i| i.severity == Severity::Info).count(), "{}: info count", e.name);
        match &e.expect {
            ExpectEntry::Decode { frames, dofs, .. } => {
                assert!(r.valid && errors.is_empty(), "{}: errors on a valid vector: {errors:?}", e.name);
                let s = r.summary.as_ref().unwrap_or_else(|| panic!("{}: no summary", e.name));
                assert_eq!((s.frames, s.source_dofs), (*frames, *dofs), "{}: summary", e.name);
            }
            ExpectEntry::Reject { error, offset, .. } => {
                assert!(!r.valid, "{}", e.name);
                assert_eq!(errors.len(), 1, "{}: exactly one error: {errors:?}", e.name);
                assert_eq!((errors[0].code.as_str(), errors[0].offset), (error.as_str(), *offset), "{}", e.name);
            }
        }
    }
}

/// The validator's whole report on every vector: each issue with its code, severity,
/// offset and message (the counts and first positions the messages give are part of
/// the report), and the summary.
#[test]
fn validator_reports_snapshot() {
    let mut all = serde_json::Map::new();
    for e in manifest().vectors {
        let r = sibap::validator::validate(&read(&e.file));
        let mut v = serde_json::to_value(&r).expect("a report serialises");
        let o = v.as_object_mut().expect("an object");
        o.remove("validator");
        // The text form `sibap validate` prints, line by line.
        let text: Vec<serde_json::Value> = r.to_text(&e.name).lines().map(|l| serde_json::Value::String(l.trim_end().to_string())).collect();
        o.insert("text".into(), serde_json::Value::Array(text));
        all.insert(e.name.clone(), v);
    }
    insta::assert_json_snapshot!("validator_reports", all);
}

/// `(offset of the length field, type, payload length)` of every chunk, read
/// without the library.
fn chunks(bytes: &[u8]) -> Vec<(u64, [u8; 4], u32)> {
    let mut out = Vec::new();
    let mut at = 8usize;
    while at + 12 <= bytes.len() {
        let len = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
        out.push((at as u64, bytes[at + 4..at + 8].try_into().unwrap(), len));
        at += 12 + len as usize;
    }
    out
}

/// Every reference entry point with `limits`: the whole-file decoder, the streaming
/// decoder in one-byte pieces, the model reader and the validator agree on one
/// result, which is returned.
fn with_limits(bytes: &[u8], limits: Limits, what: &str) -> End {
    let opts = DecoderOptions::default().with_limits(limits);
    let whole = decode(bytes, opts).map(|_| ()).map_err(|e| (e.code, e.offset));
    let mut dec = StreamDecoder::new(opts);
    let mut streamed = Ok(());
    for b in bytes.chunks(1) {
        if let Err(e) = dec.feed(b, &mut |_| {}) {
            streamed = Err((e.code, e.offset));
            break;
        }
    }
    if streamed.is_ok() {
        streamed = dec.finish().map_err(|e| (e.code, e.offset));
    }
    let model = SibFile::read(bytes, &limits).map(|_| ()).map_err(|e| (e.code, e.offset));
    let report = sibap::validator::validate_with(bytes, &limits);
    let validated = match report.issues.iter().find(|i| i.severity == Severity::Error) {
        None => Ok(()),
        Some(i) => Err((ErrorCode::from_name(&i.code).expect("a spec code"), i.offset)),
    };
    assert_eq!(whole, streamed, "{what}: whole and streaming");
    assert_eq!(whole, model, "{what}: decoder and model reader");
    assert_eq!(whole, validated, "{what}: decoder and validator");
    whole
}

/// Spec 8, [R-LIMIT-1]: each limit set one below a valid vector's value rejects it
/// with `LIMIT_EXCEEDED` at the field (the decoded size at `frame_count`; a chunk
/// length at its `length` field, the first chunk past the limit; `J` at `skel`'s
/// `joint_count`), and set equal to the value accepts it.
#[test]
fn every_limit_is_applied_at_its_field_and_equality_passes() {
    let mut checked = [0usize; 5];
    // (Compact vectors: their limits are pinned by the x-limit-compact-* vectors; the
    // chunk offsets here are SIB 1.x's.)
    for e in manifest().vectors.into_iter().filter(|e| !e.is_compact()) {
        let ExpectEntry::Decode { .. } = &e.expect else { continue };
        let bytes = read(&e.file);
        let h = sibap::read_header(&bytes, &Limits::default()).unwrap();
        let (n, big_m) = (h.frame_count, h.source_dofs as u32);
        let exceeded = |at: u64| Err((ErrorCode::LimitExceeded, at));
        let name = &e.name;
        let d = Limits::default();
        if n > 1 {
            assert_eq!(with_limits(&bytes, d.with_max_frames(n - 1), &format!("{name}: n - 1")), exceeded(16 + 12));
            checked[0] += 1;
        }
        assert_eq!(with_limits(&bytes, d.with_max_frames(n), &format!("{name}: n")), Ok(()));
        if big_m > 1 {
            assert_eq!(with_limits(&bytes, d.with_max_source_dofs(big_m - 1), &format!("{name}: M - 1")), exceeded(16 + 16));
            checked[1] += 1;
        }
        assert_eq!(with_limits(&bytes, d.with_max_source_dofs(big_m), &format!("{name}: M")), Ok(()));
        let decoded = 4 * n as u64 * big_m as u64;
        assert_eq!(with_limits(&bytes, d.with_max_decoded_bytes(decoded - 1), &format!("{name}: 4nM - 1")), exceeded(16 + 12));
        assert_eq!(with_limits(&bytes, d.with_max_decoded_bytes(decoded), &format!("{name}: 4nM")), Ok(()));
        checked[2] += 1;
        let list = chunks(&bytes);
        let longest = list.iter().map(|c| c.2).max().unwrap();
        if longest > 0 {
            let first_past = list.iter().find(|c| c.2 == longest).unwrap().0;
            assert_eq!(with_limits(&bytes, d.with_max_chunk_bytes(longest - 1), &format!("{name}: chunk - 1")), exceeded(first_past));
            checked[3] += 1;
        }
        assert_eq!(with_limits(&bytes, d.with_max_chunk_bytes(longest), &format!("{name}: chunk")), Ok(()));
        if let Some(&(at, _, _)) = list.iter().find(|c| &c.1 == b"skel") {
            let joints = u16::from_le_bytes([bytes[at as usize + 8 + 2], bytes[at as usize + 8 + 3]]) as u32;
            assert_eq!(with_limits(&bytes, d.with_max_joints(joints - 1), &format!("{name}: J - 1")), exceeded(at + 8 + 2));
            assert_eq!(with_limits(&bytes, d.with_max_joints(joints), &format!("{name}: J")), Ok(()));
            checked[4] += 1;
        }
    }
    assert!(checked.iter().all(|&c| c >= 5), "limits exercised on too few vectors: {checked:?}");
}

/// Every valid SIB 1.x vector (recovery works on chunks; a compact file has one CRC
/// and no chunks): its entry, bytes, expected output (bits), `n` and `M`.
fn valid_vectors() -> impl Iterator<Item = (sibap::conformance::Entry, Vec<u8>, Vec<u32>, u32, usize)> {
    manifest().vectors.into_iter().filter(|e| !e.is_compact()).filter_map(|e| {
        let ExpectEntry::Decode { output, .. } = &e.expect else { return None };
        let bytes = read(&e.file);
        let clean = expected_bits(&read(output));
        let h = sibap::read_header(&bytes, &Limits::default()).unwrap();
        let (n, m) = (h.frame_count, h.source_dofs as usize);
        Some((e, bytes, clean, n, m))
    })
}

/// A file's chunks as `(type, payload)`, and a file from them (each CRC computed;
/// `bad_crc` names a chunk whose CRC is flipped).
fn split(bytes: &[u8]) -> Vec<([u8; 4], Vec<u8>)> {
    chunks(bytes).into_iter().map(|(at, ty, len)| (ty, bytes[at as usize + 8..at as usize + 8 + len as usize].to_vec())).collect()
}

fn join(parts: &[([u8; 4], Vec<u8>)], bad_crc: Option<usize>) -> Vec<u8> {
    let mut out = sibap::format::SIGNATURE.to_vec();
    for (i, (ty, p)) in parts.iter().enumerate() {
        out.extend_from_slice(&(p.len() as u32).to_le_bytes());
        out.extend_from_slice(ty);
        out.extend_from_slice(p);
        let mut h = crc32fast::Hasher::new();
        h.update(ty);
        h.update(p);
        let crc = h.finalize() ^ if bad_crc == Some(i) { 0x5A } else { 0 };
        out.extend_from_slice(&crc.to_le_bytes());
    }
    out
}

/// One recovery case: `damaged` decoded with `ResumeAtAnchor` loses exactly `lost`
/// (the other frames are `clean`'s; a lost frame repeats the last frame before it),
/// through `decode`, `decode_into` and the streaming decoder's `Lost` events.
fn recovers(damaged: &[u8], clean: &[u32], m: usize, lost: Vec<std::ops::Range<u32>>, what: &str) {
    let opts = DecoderOptions::default().with_recovery(sibap::Recovery::ResumeAtAnchor);
    let d = decode(damaged, opts).unwrap_or_else(|err| panic!("{what}: {err}"));
    assert_eq!(d.lost, lost, "{what}: lost ranges");
    assert_eq!(d.lost_frames(), lost.iter().map(|r| (r.end - r.start) as u64).sum::<u64>(), "{what}: lost_frames");
    let got = bits(&d.frames);
    assert_eq!(got.len(), clean.len(), "{what}: n rows");
    for i in 0..clean.len() / m {
        let want = lost.iter().find(|r| r.contains(&(i as u32))).map_or(i, |r| r.start as usize - 1);
        assert!(got[i * m..(i + 1) * m] == clean[want * m..(want + 1) * m], "{what}: frame {i}");
    }
    let mut buf = vec![0f32; clean.len()];
    let into = decode_into(damaged, &mut buf, opts).unwrap_or_else(|err| panic!("{what}: decode_into: {err}"));
    assert!(into.lost == d.lost && into.lost_frames() == d.lost_frames() && bits(&buf) == got, "{what}: decode_into");
    let mut dec = StreamDecoder::new(opts);
    let mut events = Vec::new();
    for piece in damaged.chunks(1) {
        dec.feed(piece, &mut |ev| {
            if let Event::Lost { first_frame, count } = ev {
                events.push(first_frame..first_frame + count);
            }
        })
        .unwrap();
    }
    dec.finish().unwrap();
    assert_eq!(events, d.lost, "{what}: streaming Lost events");
}

/// Spec 7.3, the reference decoder's recovery mode: a `SEGM` whose CRC fails, or that
/// fails a check of section 5 (here its `row_count`, with the CRC made good), is
/// skipped, and so is every following `SEGM` up to the next anchored one whose
/// `first_frame` is a segment boundary past the loss, where decoding resumes; the
/// frames in between are reported lost (to `n` when no anchor follows), every other
/// frame is the intact file's. Checked for every segment of every valid vector. And a
/// damaged anchored segment followed by an intact copy of itself (a resend) loses
/// nothing: the copy's `first_frame` is where the loss began.
#[test]
fn recovery_resumes_at_the_next_anchor() {
    let (mut damaged, mut resent) = (0, 0);
    for (e, bytes, clean, n, m) in valid_vectors() {
        let parts = split(&bytes);
        assert!(join(&parts, None) == bytes, "{}: the chunks rejoin to the file", e.name);
        let segs: Vec<(usize, u32, bool)> = parts
            .iter()
            .enumerate()
            .filter(|(_, (ty, _))| ty == b"SEGM")
            .map(|(i, (_, p))| (i, u32::from_le_bytes(p[..4].try_into().unwrap()), p[7] & 1 == 1))
            .collect();
        for (k, &(i, first, anchored)) in segs.iter().enumerate() {
            let resume = segs[k + 1..].iter().find(|s| s.2).map_or(n, |s| s.1);
            let what = format!("{}: segment {k}", e.name);
            recovers(&join(&parts, Some(i)), &clean, m, vec![first..resume], &format!("{what}, CRC damaged"));
            let mut bad = parts.clone();
            bad[i].1[4..6].copy_from_slice(&0u16.to_le_bytes());
            recovers(&join(&bad, None), &clean, m, vec![first..resume], &format!("{what}, row_count 0"));
            damaged += 1;
            if anchored {
                let mut again = parts.clone();
                again.insert(i + 1, parts[i].clone());
                recovers(&join(&again, Some(i)), &clean, m, vec![], &format!("{what}, damaged then resent"));
                resent += 1;
            }
            // A copy that says first_frame 0 after the damage is not a resume point
            // (and must not underflow a boundary test).
            let mut zero = parts.clone();
            let mut copy = parts[i].clone();
            copy.1[..4].copy_from_slice(&0u32.to_le_bytes());
            copy.1[7] |= 1;
            zero.insert(i + 1, copy);
            recovers(&join(&zero, Some(i)), &clean, m, vec![first..resume], &format!("{what}, damaged, then a copy at first_frame 0"));
            // A stale copy of an earlier anchored segment after the damage is not a
            // resume point (its first_frame is before the loss): skipped.
            if let Some(&(j, _, true)) = k.checked_sub(1).map(|p| &segs[p]) {
                let mut stale = parts.clone();
                stale.insert(i + 1, parts[j].clone());
                recovers(&join(&stale, Some(i)), &clean, m, vec![first..resume], &format!("{what}, damaged, then segment {} again", k - 1));
            }
        }
    }
    assert!(damaged >= 100 && resent >= 5, "{damaged} damaged segments, {resent} resent");
}

/// `Recovery::Salvage` (the reference's own mode beyond spec 7.3): a valid vector cut
/// at the end of each of its chunks after `HEAD` keeps the frames of its complete
/// segments; the rest of the `n` frames repeat the last of them and are lost, and the
/// decode stops with `TRUNCATED`, through `decode` and `decode_into` alike. Strict
/// mode refuses every cut.
#[test]
fn salvage_keeps_the_complete_segments_of_a_cut_file() {
    let mut cuts = 0;
    for (e, bytes, clean, n, m) in valid_vectors() {
        let list = chunks(&bytes);
        // After chunk k: the frames decoded so far are 1 + the rows of the SEGMs up to k.
        let mut done = 1u32;
        for &(at, ty, len) in &list[..list.len() - 1] {
            if &ty == b"SEGM" {
                done += u16::from_le_bytes([bytes[at as usize + 8 + 4], bytes[at as usize + 8 + 5]]) as u32;
            }
            let end = at as usize + 12 + len as usize;
            let cut = &bytes[..end];
            let what = format!("{} cut after the chunk at {at}", e.name);
            let opts = DecoderOptions::default().with_recovery(sibap::Recovery::Salvage);
            let d = decode(cut, opts).unwrap_or_else(|err| panic!("{what}: {err}"));
            let stop = d.stopped_by.as_ref().unwrap_or_else(|| panic!("{what}: no stop"));
            assert_eq!((stop.code, stop.offset), (ErrorCode::Truncated, end as u64), "{what}");
            let want_lost: Vec<std::ops::Range<u32>> = if done < n { vec![done..n] } else { vec![] };
            assert_eq!(d.lost, want_lost, "{what}: lost");
            let got = bits(&d.frames);
            assert_eq!(got.len(), n as usize * m, "{what}: n rows");
            for i in 0..n as usize {
                let want = i.min(done as usize - 1);
                assert!(got[i * m..(i + 1) * m] == clean[want * m..(want + 1) * m], "{what}: frame {i}");
            }
            let mut buf = vec![0f32; n as usize * m];
            let into = decode_into(cut, &mut buf, opts).unwrap_or_else(|err| panic!("{what}: decode_into: {err}"));
            assert!(into.lost == d.lost && into.stopped_by == d.stopped_by && bits(&buf) == got, "{what}: decode_into");
            assert!(decode(cut, DecoderOptions::default()).is_err(), "{what}: strict mode accepts a cut file");
            cuts += 1;
        }
    }
    assert!(cuts > 100, "{cuts} cuts");
}
