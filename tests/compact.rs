//! Compact files (spec 14, SIB 1.5): the format crate's writer and reader.
//!
//! - Every valid conformance vector, written as a compact file, decodes to the
//!   vector's expected output bit for bit, whole and push-style, and its expansion
//!   re-compacts to the same bytes.
//! - A compact file's size is spec 14.7's formula, computed here from the header.
//! - Each fault of the compact layer, and each rule of the expansion reached through
//!   it, fails with its code at the compact offset spec 14.6 gives (files built here
//!   byte by byte from the spec's tables, not by the writer).
//! - Hostile compact files (random bytes behind the magic, the CRC repaired) never
//!   panic, report offsets inside the input, and allocate within a bound.

use sibap::compact::{self, put_varint, Streams};
use sibap::conformance::{ExpectEntry, Manifest};
use sibap::{decode, DecoderOptions, ErrorCode, Event, Limits, SibFile};

#[global_allocator]
static ALLOC: sibap_testkit::heap::Counting = sibap_testkit::heap::Counting;

use sibap_testkit::heap::{peak_of, SERIAL};

fn suite() -> (std::path::PathBuf, Manifest) {
    let dir = sibap_testkit::workspace_root().join("conformance");
    let manifest = serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    (dir, manifest)
}

/// Append the CRC-32 of everything so far (spec 14.3, `crc`).
fn seal(mut body: Vec<u8>) -> Vec<u8> {
    let crc = crc32fast::hash(&body);
    body.extend_from_slice(&crc.to_le_bytes());
    body
}

/// Recompute the last four bytes after a change.
fn reseal(bytes: &[u8]) -> Vec<u8> {
    seal(bytes[..bytes.len() - 4].to_vec())
}

/// The reference's error, which the model's own compact reader must give too.
fn error_of(bytes: &[u8]) -> (ErrorCode, u64) {
    let e = compact::decode(bytes, DecoderOptions::default()).expect_err("the file must be rejected");
    let model = SibFile::read_compact(bytes, &Limits::default()).expect_err("the model must reject it too");
    assert_eq!((model.code, model.offset), (e.code, e.offset), "the model's compact reader disagrees");
    (e.code, e.offset)
}

/// Both compact readers on `bytes`: the same header and frames, or the same error.
fn readers_agree(bytes: &[u8], limits: Limits) -> Result<(), String> {
    let a = compact::decode(bytes, DecoderOptions::default().with_limits(limits)).map(|d| (d.header, bits(&d.frames))).map_err(|e| (e.code, e.offset));
    let b = SibFile::read_compact(bytes, &limits).map(|f| (f.header.clone(), bits(&f.frames()))).map_err(|e| (e.code, e.offset));
    match (a, b) {
        (Ok(a), Ok(b)) if a == b => Ok(()),
        (Err(a), Err(b)) if a == b => Ok(()),
        (a, b) => Err(format!("compact::decode {:?} but SibFile::read_compact {:?}", a.map(|_| ()), b.map(|_| ()))),
    }
}

fn frames_pushed(bytes: &[u8]) -> Result<Vec<f32>, sibap::SibError> {
    let mut frames = Vec::new();
    compact::decode_events(bytes, DecoderOptions::default(), &mut |ev| {
        if let Event::Frame { values, .. } = ev {
            frames.extend_from_slice(values)
        }
    })?;
    Ok(frames)
}

fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn every_valid_vector_round_trips_through_a_compact_file() {
    let (dir, manifest) = suite();
    let (mut files, mut prefix, mut smaller) = (0, 0, 0);
    for v in &manifest.vectors {
        let ExpectEntry::Decode { output, .. } = &v.expect else { continue };
        let bytes = std::fs::read(dir.join(&v.file)).unwrap();
        if compact::is_compact(&bytes) {
            continue; // compact vectors are the suite's own business
        }
        let want: Vec<u32> = std::fs::read(dir.join(output)).unwrap().chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect();
        let file = SibFile::read(&bytes, &manifest.limits.into()).unwrap();
        for streams in [Streams::Keep, Streams::Smallest] {
            let written = compact::write(&file, streams).unwrap();
            let c = &written.bytes;
            let decoded = compact::decode(c, DecoderOptions::default()).unwrap_or_else(|e| panic!("{} ({streams:?}): {e}", v.name));
            assert!(bits(&decoded.frames) == want, "{} ({streams:?}): frames differ from the expected output", v.name);
            assert!(bits(&frames_pushed(c).unwrap()) == want, "{} ({streams:?}): push decoding differs", v.name);
            assert_eq!(decoded.header.column_order, file.header.column_order, "{}", v.name);
            assert_eq!(written.dropped_chunks, file.ancillary.len() + file.skeleton.is_some() as usize, "{}", v.name);
            // The expansion is a SIB 1.4 file that decodes alike and re-compacts to the same bytes.
            let sib = compact::expand(c, &Limits::default()).unwrap();
            assert!(sib.len() <= compact::expansion_bound(c.len()), "{}: expansion {} > bound", v.name, sib.len());
            assert!(bits(&decode(&sib, DecoderOptions::default()).unwrap().frames) == want, "{}: the expansion decodes differently", v.name);
            let again = compact::write(&SibFile::read(&sib, &Limits::default()).unwrap(), Streams::Keep).unwrap();
            assert_eq!(&again.bytes, c, "{} ({streams:?}): the expansion re-compacts to other bytes", v.name);
            // The validator reads it through both compact readers and maps the
            // expansion's findings into the compact file.
            let report = sibap::validator::validate(c);
            assert!(report.valid && report.compact.as_ref().unwrap().expansion_bytes == Some(sib.len() as u64), "{}: {:?}", v.name, report.issues);
            assert!(report.issues.iter().all(|i| i.offset < c.len() as u64), "{}: {:?}", v.name, report.issues);
            if streams == Streams::Smallest {
                prefix += written.prefix_segments;
                smaller += (c.len() < bytes.len()) as usize;
            }
        }
        files += 1;
    }
    println!("{files} valid vectors round-trip; {smaller} are smaller as compact files; {prefix} segments chose mode 3");
    assert!(files > 50 && prefix > 0 && smaller == files);
}

/// Spec 14.7: the size of a compact file, from its header fields and segment payloads.
fn formula_size(file: &SibFile, sib: &[u8], written: &compact::Written) -> usize {
    let uv = |v: u64| compact::varint_len(v);
    let h = &file.header;
    let (big_m, m) = (h.source_dofs as usize, h.coded_dofs());
    let mut coded: Vec<u64> = h.column_order.iter().map(|&k| k as u64).collect();
    coded.sort_unstable();
    let gap_list = |ks: &[u64]| -> usize { ks.iter().enumerate().map(|(i, &k)| uv(if i == 0 { k } else { k - ks[i - 1] - 1 })).sum() };
    let form = written.bytes[4];
    let mut size = 4 + 1 + uv(h.frame_rate.num as u64) + uv(h.frame_count as u64) + uv(big_m as u64) + uv(h.segment_frames as u64) + 4;
    if form & compact::FORM_INDEXED != 0 {
        size += uv(h.index_bits as u64) + uv(h.fdf as u64);
    }
    if form & compact::FORM_RATE_DEN != 0 {
        size += uv(h.frame_rate.den as u64);
    }
    size += if form & compact::FORM_DOF_LIST != 0 { uv(m as u64) + gap_list(&coded) } else { big_m.div_ceil(8) };
    if form & compact::FORM_ORDER_LISTED != 0 {
        size += h.column_order.iter().map(|&k| uv(k as u64)).sum::<usize>();
    }
    let stored: Vec<u64> = (0..big_m).filter(|&k| h.initial_pose[k].to_bits() != 0).map(|k| k as u64).collect();
    size += match (form >> compact::FORM_POSE_SHIFT) & 3 {
        compact::POSE_ALL => 4 * big_m,
        compact::POSE_MASK => big_m.div_ceil(8) + 4 * stored.len(),
        _ => uv(stored.len() as u64) + gap_list(&stored) + 4 * stored.len(),
    };
    // Each SEGM payload loses first_frame, row_count, mode, flags and table_len (12
    // bytes), gains mode_flags, table_len as a varint in modes 0 and 1, and, but for
    // the last segment, its length.
    let mut at = 8;
    let mut segs = Vec::new();
    while at < sib.len() {
        let len = u32::from_le_bytes(sib[at..at + 4].try_into().unwrap()) as usize;
        if &sib[at + 4..at + 8] == b"SEGM" {
            segs.push(&sib[at + 8..at + 8 + len]);
        }
        at += 12 + len;
    }
    for (s, p) in segs.iter().enumerate() {
        let mut body = 1 + p.len() - 12;
        if p[6] <= 1 {
            body += uv(u32::from_le_bytes(p[8..12].try_into().unwrap()) as u64);
        }
        size += body + if s + 1 < segs.len() { uv(body as u64) } else { 0 };
    }
    size
}

#[test]
fn compact_sizes_are_the_spec_formula_and_each_form_is_the_smallest() {
    let (dir, manifest) = suite();
    let mut seen_forms = std::collections::BTreeSet::new();
    for v in &manifest.vectors {
        let ExpectEntry::Decode { .. } = &v.expect else { continue };
        let bytes = std::fs::read(dir.join(&v.file)).unwrap();
        if compact::is_compact(&bytes) {
            continue;
        }
        let file = SibFile::read(&bytes, &manifest.limits.into()).unwrap();
        let written = compact::write(&file, Streams::Keep).unwrap();
        let mut bare = file.clone();
        bare.skeleton = None;
        bare.ancillary.clear();
        let sib = bare.write().unwrap();
        assert_eq!(written.bytes.len(), formula_size(&file, &sib, &written), "{}", v.name);
        let form = written.bytes[4];
        seen_forms.insert(form);
        // The pose form is the smallest of the three (ties: the lowest).
        let h = &file.header;
        let big_m = h.source_dofs as usize;
        let stored: Vec<usize> = (0..big_m).filter(|&k| h.initial_pose[k].to_bits() != 0).collect();
        let list: usize = compact::varint_len(stored.len() as u64)
            + stored.iter().enumerate().map(|(i, &k)| compact::varint_len((if i == 0 { k } else { k - stored[i - 1] - 1 }) as u64)).sum::<usize>();
        let sizes = [4 * big_m, big_m.div_ceil(8) + 4 * stored.len(), list + 4 * stored.len()];
        let best = (0..3u8).min_by_key(|&i| (sizes[i as usize], i)).unwrap();
        assert_eq!((form >> compact::FORM_POSE_SHIFT) & 3, best, "{}: pose form", v.name);
        assert_eq!(form & compact::FORM_ORDER_LISTED != 0, !h.column_order_is_sorted(), "{}", v.name);
        assert_eq!(form & compact::FORM_RATE_DEN != 0, h.frame_rate.den != 1, "{}", v.name);
    }
    // The vectors reach every pose form and both column-order forms.
    for (what, bit) in [("pose form 1", 1 << 3), ("pose form 2", 2 << 3), ("listed order", compact::FORM_ORDER_LISTED), ("a DOF list", compact::FORM_DOF_LIST)]
    {
        assert!(seen_forms.iter().any(|f| f & (3 << 3 | compact::FORM_ORDER_LISTED | compact::FORM_DOF_LIST) & bit == bit), "no vector gives {what}");
    }
}

/// The file of spec 14.7's example, byte by byte from the layout tables: 5 frames of
/// the BAP profile at 25 fps, `M = 40`, DOF 3 coded and stored (−36.0), `n_d = 4`, one
/// mode-3 segment of 4 rows whose column has model 0 (no stream).
fn tiny() -> Vec<u8> {
    let mut b = compact::MAGIC.to_vec();
    b.push(compact::FORM_BAP | compact::FORM_DOF_LIST | compact::POSE_LIST << compact::FORM_POSE_SHIFT); // 4: form
    b.extend([25, 5, 40, 1, 4]); // 5: rate_num, 6: n, 7: M, 8: m, 9: n_d
    b.push(3); // 10: the coded DOF, 3
    b.extend([1, 3]); // 11: p = 1, 12: its DOF, 3
    b.extend((-36.0f32).to_le_bytes()); // 13..17: the stored value
    b.extend([3, 0, 0, 0]); // 17: mode_flags (mode 3), 18..21: step 0, predictor 0, model 0
    seal(b) // 21..25: crc
}

/// Offsets in [`tiny`].
const FORM: u64 = 4;
const N_AT: u64 = 6;
const M_AT: u64 = 7;
const COUNT_AT: u64 = 8;
const GAP_AT: u64 = 10;
const SEG_AT: u64 = 17;

/// The bytes of the first table after `marker` in spec/SIB.md whose rows are
/// `| offset | `XX XX ..` | ...`, concatenated in row order (offsets checked).
fn spec_table_bytes(marker: &str) -> Vec<u8> {
    let spec = std::fs::read_to_string(sibap_testkit::workspace_root().join("spec/SIB.md")).unwrap();
    let at = spec.find(marker).unwrap_or_else(|| panic!("spec/SIB.md has no {marker:?}"));
    let mut out = Vec::new();
    for line in spec[at..].lines().skip_while(|l| !l.starts_with('|')).take_while(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let (Ok(offset), Some(hex)) = (cells[1].parse::<usize>(), cells[2].strip_prefix('`').and_then(|c| c.strip_suffix('`'))) else { continue };
        assert_eq!(offset, out.len(), "{marker}: row at {offset}");
        out.extend(hex.split(' ').map(|h| u8::from_str_radix(h, 16).unwrap()));
    }
    out
}

#[test]
fn the_spec_example_is_the_tabled_tiny_file_and_its_expansion() {
    let b = tiny();
    assert_eq!(b, spec_table_bytes("The compact file is these 25 bytes:"), "spec 14.7's example");
    let sib = compact::expand(&b, &Limits::default()).unwrap();
    assert_eq!(sib, spec_table_bytes("Its expansion is this 97-byte SIB 1.4 file"), "spec 14.7's expansion");
    let d = compact::decode(&b, DecoderOptions::default()).unwrap();
    assert_eq!((d.header.frame_count, d.header.source_dofs, d.header.column_order.clone()), (5, 40, vec![3]));
    assert_eq!(d.header.version_minor, 4);
    let mut want = vec![0f32; 5 * 40];
    (0..5).for_each(|t| want[t * 40 + 3] = -36.0);
    assert_eq!(bits(&d.frames), bits(&want));
    for streams in [Streams::Keep, Streams::Smallest] {
        assert_eq!(compact::write(&SibFile::read(&sib, &Limits::default()).unwrap(), streams).unwrap().bytes, b);
    }
    // The faults spec 14.7 lists for this file.
    let with = |at: usize, byte: u8| {
        let mut x = b.clone();
        x[at] = byte;
        reseal(&x)
    };
    let nan = {
        let mut x = b.clone();
        x[13..17].copy_from_slice(&f32::NAN.to_le_bytes());
        reseal(&x)
    };
    for (what, file, code, offset) in [
        ("n = 0", with(6, 0), ErrorCode::BadField, 6),
        ("n = 1", with(6, 1), ErrorCode::TrailingData, 17),
        ("M = 0", with(7, 0), ErrorCode::BadField, 8),
        ("DOF 40", with(10, 0x28), ErrorCode::BadField, 10),
        ("a NaN", nan, ErrorCode::NonFinite, 13),
        ("mode 4", with(17, 4), ErrorCode::UnknownCodingMode, 17),
        ("an anchor without its bytes", with(17, 0x13), ErrorCode::BadLength, 17),
        ("predictor 3", with(19, 3), ErrorCode::BadField, 19),
        ("model 1 without a stream", with(20, 1), ErrorCode::BadLength, 17),
    ] {
        assert_eq!(error_of(&file), (code, offset), "{what}");
    }
}

#[test]
fn faults_of_the_compact_layer_have_their_codes_and_offsets() {
    let b = tiny();
    let end = (b.len() - 4) as u64;
    let edit = |at: usize, with: &[u8], drop: usize| -> Vec<u8> {
        let mut body = b[..b.len() - 4].to_vec();
        body.splice(at..at + drop, with.iter().copied());
        seal(body)
    };
    let cases: Vec<(&str, Vec<u8>, ErrorCode, u64)> = vec![
        ("a SIB signature byte", [&[0x8A, b'S', b'I', b'x'][..], &b[4..]].concat(), ErrorCode::BadSignature, 0),
        ("a prefix of the magic", b[..3].to_vec(), ErrorCode::Truncated, 3),
        ("8 bytes", seal(b[..4].to_vec()), ErrorCode::Truncated, 8),
        (
            "the CRC",
            {
                let mut x = b.clone();
                x[10] ^= 1;
                x
            },
            ErrorCode::BadCrc,
            end,
        ),
        ("form bit 7", edit(4, &[b[4] | 0x80], 1), ErrorCode::BadField, FORM),
        ("pose form 3", edit(4, &[b[4] | 3 << 3], 1), ErrorCode::BadField, FORM),
        ("a varint off its shortest form", edit(N_AT as usize, &[0x85, 0x00], 1), ErrorCode::BadField, N_AT),
        ("source_dofs above 65535", edit(M_AT as usize, &[0x80, 0x80, 0x04], 1), ErrorCode::BadField, M_AT),
        ("a 6-byte varint", edit(N_AT as usize, &[0x85, 0x80, 0x80, 0x80, 0x80, 0x00], 1), ErrorCode::BadField, N_AT),
        ("a varint above 2^32 - 1", edit(N_AT as usize, &[0xFF, 0xFF, 0xFF, 0xFF, 0x1F], 1), ErrorCode::BadField, N_AT),
        ("coded_dofs above M", edit(COUNT_AT as usize, &[41], 1), ErrorCode::BadField, COUNT_AT),
        ("a coded DOF not below M", edit(GAP_AT as usize, &[40], 1), ErrorCode::BadField, GAP_AT),
        ("a field running into the CRC", seal(b[..9].to_vec()), ErrorCode::Truncated, 9),
        ("an empty last segment", seal(b[..SEG_AT as usize].to_vec()), ErrorCode::Truncated, SEG_AT),
    ];
    for (what, file, code, offset) in cases {
        assert_eq!(error_of(&file), (code, offset), "{what}");
        assert_eq!(frames_pushed(&file).map(|_| ()).unwrap_err().code, code, "{what}: push decoding");
    }
}

/// A compact file with segments of modes 0, 1 and 2 (two rows each, DOFs 0 and 1
/// coded, `F = 0`), in the writer's own bytes: `(file, offsets of each segment's
/// first byte)`.
fn three_segments() -> (Vec<u8>, Vec<usize>) {
    let mut b = compact::MAGIC.to_vec();
    b.push(compact::FORM_INDEXED); // generic profile, mask, increasing order, pose form 0
    b.extend([8, 30, 7, 2, 0, 2]); // b = 8, 30 fps, n = 7, M = 2, F = 0, n_d = 2
    b.push(0b11); // dof_mask
    b.extend(1.0f32.to_le_bytes());
    b.extend(2.0f32.to_le_bytes());
    let mut starts = Vec::new();
    // Segment 0, dense: table [0.5, -0.5], indices (0, 1), (1, 1).
    let mut s0 = vec![0u8, 2];
    s0.extend(0.5f32.to_le_bytes());
    s0.extend((-0.5f32).to_le_bytes());
    s0.extend([0, 1, 1, 1]);
    // Segment 1, sparse: table [0.25], row masks 0b01, 0b10 with one index each.
    let mut s1 = vec![1u8, 1];
    s1.extend(0.25f32.to_le_bytes());
    s1.extend([0b01, 0, 0b10, 0]);
    // Segment 2 (last, 2 rows), dense again, anchored: table_len 1, anchor [5, 6],
    // table [1.0], indices 0.
    let mut s2 = vec![0x10u8, 1];
    s2.extend(5.0f32.to_le_bytes());
    s2.extend(6.0f32.to_le_bytes());
    s2.extend(1.0f32.to_le_bytes());
    s2.extend([0, 0, 0, 0]);
    for s in [&s0, &s1] {
        starts.push(b.len());
        put_varint(&mut b, s.len() as u64);
        b.extend_from_slice(s);
    }
    starts.push(b.len());
    b.extend_from_slice(&s2);
    (seal(b), starts)
}

#[test]
fn a_hand_built_file_of_every_mode_decodes_to_its_frames() {
    let (b, _) = three_segments();
    let d = compact::decode(&b, DecoderOptions::default()).unwrap();
    let want = [1.0, 2.0, 1.5, 1.5, 1.0, 1.0, 1.25, 1.0, 1.25, 1.25, 6.0, 7.0, 7.0, 8.0];
    assert_eq!(bits(&d.frames), bits(&want));
    assert!(!d.header.pose_masked && d.header.columns_sorted);
}

#[test]
fn segment_faults_and_expansion_rules_map_to_the_compact_bytes() {
    let (b, starts) = three_segments();
    let end = b.len() - 4;
    let body = &b[..end];
    let splice = |at: usize, drop: usize, with: &[u8]| -> Vec<u8> {
        let mut x = body.to_vec();
        x.splice(at..at + drop, with.iter().copied());
        seal(x)
    };
    let (s0, s1, s2) = (starts[0], starts[1], starts[2]);
    let len0 = b[s0] as usize;
    let cases: Vec<(&str, Vec<u8>, ErrorCode, usize)> = vec![
        ("a segment length of 0", splice(s0, 1, &[0]), ErrorCode::BadLength, s0),
        ("a segment length past the CRC", splice(s0, 1, &[0x7F]), ErrorCode::BadLength, s0),
        // table_len 2^14 as a 3-byte varint, segment length 1 + 2: the varint runs past the segment.
        ("table_len past its segment", splice(s0, 1 + len0, &[3, 0, 0x80, 0x80]), ErrorCode::BadLength, s0),
        ("table_len off its shortest form", splice(s0 + 2, 1, &[0x82, 0x00]).pipe(|x| fix_len(x, s0, 1)), ErrorCode::BadField, s0 + 2),
        ("index_bits 0", splice(5, 1, &[0]), ErrorCode::BadField, 5),
        ("fdf above m", splice(9, 1, &[3]), ErrorCode::BadField, 9),
        ("n = 0", splice(7, 1, &[0]), ErrorCode::BadField, 7),
        ("a NaN initial value", splice(16, 4, &f32::NAN.to_le_bytes()), ErrorCode::NonFinite, 16),
        ("a dof_mask padding bit", splice(11, 1, &[0b111]), ErrorCode::BadDofMask, 11),
        ("mode 5", splice(s1 + 1, 1, &[5]), ErrorCode::UnknownCodingMode, s1 + 1),
        ("mode_flags bit 5", splice(s1 + 1, 1, &[0x21]), ErrorCode::BadField, s1 + 1),
        ("an index out of the table", splice(s0 + 12, 1, &[2]), ErrorCode::IndexOutOfRange, s0 + 12),
        ("a dense segment one byte short", splice(s2 + 14, 1, &[]), ErrorCode::BadLength, s2),
        ("bytes after the last segment's frames", splice(end, 0, &[0]), ErrorCode::BadLength, s2),
        ("an infinite anchor", splice(s2 + 6, 4, &f32::INFINITY.to_le_bytes()), ErrorCode::NonFinite, s2 + 6),
    ];
    for (what, file, code, offset) in cases {
        assert_eq!(error_of(&file), (code, offset as u64), "{what}");
    }
    // n = 1: no segment, so the segment bytes are trailing data.
    let mut one = body[..starts[0]].to_vec();
    one[7] = 1;
    one.extend([9, 9]);
    assert_eq!(error_of(&seal(one)), (ErrorCode::TrailingData, starts[0] as u64));
    // The frames of the segments before a fault are output first.
    let damaged = splice(s2 + 2, 4, &f32::NAN.to_le_bytes());
    let mut frames = 0;
    let e = compact::decode_events(&damaged, DecoderOptions::default(), &mut |ev| frames += matches!(ev, Event::Frame { .. }) as u32).unwrap_err();
    assert_eq!((e.code, frames), (ErrorCode::NonFinite, 5));
}

/// Rewrite the length varint (one byte) at `at` by `delta`.
fn fix_len(mut sealed: Vec<u8>, at: usize, delta: i32) -> Vec<u8> {
    sealed[at] = (sealed[at] as i32 + delta) as u8;
    reseal(&sealed)
}

trait Pipe: Sized {
    fn pipe<T>(self, f: impl FnOnce(Self) -> T) -> T {
        f(self)
    }
}
impl<T> Pipe for T {}

#[test]
fn stream_faults_in_a_copied_body_are_reported_inside_it() {
    // Mode 2 and mode 3 vectors, compacted; every byte of their predictive segments'
    // streams flipped in turn, the CRC repaired: the compact error is the expansion's
    // error moved by the body's place, since a body is copied byte for byte.
    let (dir, manifest) = suite();
    let mut checked = 0;
    for v in manifest.vectors.iter().filter(|v| matches!(v.expect, ExpectEntry::Decode { .. }) && (v.name.contains("pred") || v.name.contains("prefix"))) {
        let bytes = std::fs::read(dir.join(&v.file)).unwrap();
        if compact::is_compact(&bytes) {
            continue;
        }
        let file = SibFile::read(&bytes, &manifest.limits.into()).unwrap();
        let c = compact::write(&file, Streams::Keep).unwrap().bytes;
        let sib = compact::expand(&c, &Limits::default()).unwrap();
        // The last segment's body ends at the compact CRC and at its SEGM chunk's CRC.
        let c_end = c.len() - 4;
        let seg_start = last_chunk_start(&sib, b"SEGM");
        let len = u32::from_le_bytes(sib[seg_start..seg_start + 4].try_into().unwrap()) as usize;
        let payload_end = seg_start + 8 + len;
        for back in 1..=32.min(len - 12) {
            let mut x = c.clone();
            x[c_end - back] ^= 0x5A;
            let x = reseal(&x);
            // The same byte flipped in the expansion, its SEGM chunk's CRC repaired.
            let mut y = sib.clone();
            y[payload_end - back] ^= 0x5A;
            let crc = crc32fast::hash(&y[seg_start + 4..payload_end]);
            y[payload_end..payload_end + 4].copy_from_slice(&crc.to_le_bytes());
            let want = decode(&y, DecoderOptions::default()).map(|d| bits(&d.frames)).map_err(|e| (e.code, e.offset));
            let got = compact::decode(&x, DecoderOptions::default()).map(|d| bits(&d.frames)).map_err(|e| (e.code, e.offset));
            match (want, got) {
                (Ok(a), Ok(b)) => assert!(a == b, "{} byte -{back}: frames differ", v.name),
                (Err((code, off)), Err((c2, off2))) => {
                    assert_eq!(code, c2, "{} byte -{back}", v.name);
                    // Inside the copied body, or just past it: as far from its end.
                    let from_end = payload_end as i64 - off as i64;
                    if (0..=len as i64 - 12).contains(&from_end) {
                        assert_eq!(c_end as i64 - off2 as i64, from_end, "{} byte -{back}: offset", v.name);
                        checked += 1;
                    }
                }
                (a, b) => panic!("{} byte -{back}: expansion {a:?} but compact {b:?}", v.name),
            }
        }
    }
    assert!(checked > 20, "only {checked} faults reached");
}

fn last_chunk_start(sib: &[u8], kind: &[u8; 4]) -> usize {
    let (mut at, mut last) = (8, 0);
    while at < sib.len() {
        let len = u32::from_le_bytes(sib[at..at + 4].try_into().unwrap()) as usize;
        if &sib[at + 4..at + 8] == kind {
            last = at;
        }
        at += 12 + len;
    }
    last
}

mod hostile {
    use super::*;
    use proptest::prelude::*;

    /// Valid compact files to mutate: the hand-built ones and a few vectors compacted.
    fn valid_files() -> Vec<Vec<u8>> {
        let (dir, manifest) = suite();
        let mut out = vec![tiny(), three_segments().0];
        for v in manifest.vectors.iter().filter(|v| matches!(v.expect, ExpectEntry::Decode { .. })).step_by(7) {
            let bytes = std::fs::read(dir.join(&v.file)).unwrap();
            if !compact::is_compact(&bytes) && bytes.len() < 4096 {
                out.push(compact::write(&SibFile::read(&bytes, &manifest.limits.into()).unwrap(), Streams::Smallest).unwrap().bytes);
            }
        }
        out
    }

    /// Decode `file` under a 1 MiB output limit; check the bounds every input must keep.
    fn check_bounded(file: &[u8]) -> Result<Option<ErrorCode>, TestCaseError> {
        let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let opts = DecoderOptions::default().with_limits(Limits::default().with_max_decoded_bytes(1 << 20));
        let (peak, whole) = peak_of(|| compact::decode(file, opts));
        match &whole {
            Err(e) => prop_assert!(e.offset <= file.len() as u64, "{e}"),
            Ok(d) => prop_assert!(d.frames.len() * 4 <= 1 << 20),
        }
        // 1 MiB of frames, the decoder's tables, and a few chunks of the input's size.
        prop_assert!(peak <= (1 << 20) + (1 << 19) + 64 * file.len(), "peak {peak} for {} bytes", file.len());
        drop(_guard);
        readers_agree(file, opts.limits).map_err(TestCaseError::fail)?;
        // The validator's two readers agree too, and its first error is the decoder's.
        let report = sibap::validator::validate_with(file, &opts.limits);
        prop_assert!(report.issues.iter().all(|i| i.code != "E_READERS_DISAGREE"), "{:?}", report.issues);
        prop_assert_eq!(report.compact.as_ref().map(|c| c.container), Some("compact"));
        prop_assert_eq!(report.file_size, file.len() as u64);
        match &whole {
            Ok(_) => prop_assert!(report.valid, "{:?}", report.issues),
            Err(e) => {
                let first = report.issues.iter().find(|i| i.severity == sibap::validator::Severity::Error).unwrap();
                prop_assert_eq!((first.code.as_str(), first.offset), (e.code.name(), e.offset));
            }
        }
        let mut pushed = Vec::new();
        let events = compact::decode_events(file, opts, &mut |ev| {
            if let Event::Frame { values, .. } = ev {
                pushed.extend_from_slice(values)
            }
        });
        match (whole, events) {
            (Ok(d), Ok(())) => {
                prop_assert_eq!(bits(&d.frames), bits(&pushed));
                Ok(None)
            }
            (Err(a), Err(b)) => {
                prop_assert_eq!(&a, &b);
                Ok(Some(a.code))
            }
            (a, b) => Err(TestCaseError::fail(format!("whole {:?} vs push {:?}", a.map(|_| ()), b))),
        }
    }

    #[test]
    fn mutated_valid_files_are_rejected_or_decoded_within_bounds() {
        let files = valid_files();
        let mut seen = std::collections::BTreeMap::new();
        let mut next = 0x2545_F491_4F6C_DD1Du64;
        let mut rand = move || {
            next ^= next << 13;
            next ^= next >> 7;
            next ^= next << 17;
            next
        };
        for i in 0..3000 {
            let mut x = files[i % files.len()].clone();
            let body = x.len() - 4;
            for _ in 0..1 + rand() % 3 {
                let at = 4 + (rand() as usize) % (body - 4);
                match rand() % 3 {
                    0 => x[at] ^= 1 << (rand() % 8),
                    1 => x[at] = rand() as u8,
                    _ => x[at] = [0, 0x7F, 0x80, 0xFF][(rand() % 4) as usize],
                }
            }
            let x = reseal(&x);
            let outcome = check_bounded(&x).unwrap_or_else(|e| panic!("mutant {i}: {e}"));
            *seen.entry(outcome.map_or("decoded", |c| c.name())).or_insert(0) += 1;
        }
        println!("{seen:?}");
        // The mutants reach the compact layer's rules and the expansion's alike.
        for code in ["decoded", "BAD_FIELD", "BAD_LENGTH", "NON_FINITE", "BAD_STREAM"] {
            assert!(seen.contains_key(code), "no mutant gave {code}: {seen:?}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]
        /// Random fields behind the magic and a valid CRC.
        #[test]
        fn random_compact_files_are_rejected_or_decoded_within_bounds(form in 0u8..0x80, tail in proptest::collection::vec(any::<u8>(), 0..300)) {
            let mut body = compact::MAGIC.to_vec();
            body.push(form);
            body.extend(tail);
            check_bounded(&seal(body))?;
        }
    }
}
