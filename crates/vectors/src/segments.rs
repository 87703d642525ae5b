//! Invalid vectors of `SEGM` chunks in modes 0 and 1 (spec 5.1, 5.2): segment order,
//! row counts, modes, flags, tables, anchors, float columns, indices, payload
//! lengths and overflow.

use crate::builder::{set_f32, set_f32_bits, set_u16, set_u32, Builder};
use crate::clips::{base, base_sparse, dense, gen_segments, head_basic, Plan};
use crate::writer::{Cell, Chunk, Clip, Head, Seg};
use sibap::format::SEGM;
use sibap::ErrorCode;

pub(crate) fn invalid_segments(b: &mut Builder) {
    let clip = base();
    let f = clip.file();
    let seg_at = |i: usize| f.payload_at(i);
    // Mutate segment payload `i` (chunk index) with the CRC recomputed.
    let seg = |b: &mut Builder, name: &str, what: &str, cl: &[&str], i: usize, edit: &dyn Fn(&mut Vec<u8>), code: ErrorCode, off: u64| {
        let mut g = f.clone();
        edit(&mut g.chunks[i].payload);
        b.invalid_file(name, what, cl, &g, code, seg_at(i) + off);
    };
    // SEGMENT_ORDER (R-SEG-1)
    seg(b, "x-segorder-first-2", "the first segment says first_frame 2", &["R-SEG-1"], 1, &|p| set_u32(p, 0, 2), ErrorCode::SegmentOrder, 0);
    seg(b, "x-segorder-first-0", "the first segment says first_frame 0", &["R-SEG-1"], 1, &|p| set_u32(p, 0, 0), ErrorCode::SegmentOrder, 0);
    {
        let mut g = f.clone();
        g.chunks.insert(2, f.chunks[1].clone());
        b.invalid_file("x-segorder-repeated", "the first segment repeated", &["R-SEG-1", "R-STREAM-1"], &g, ErrorCode::SegmentOrder, f.payload_at(2));
        let mut g = f.clone();
        g.chunks.remove(2);
        b.invalid_file(
            "x-segorder-gap",
            "the second segment missing: the third arrives with first_frame 17",
            &["R-SEG-1"],
            &g,
            ErrorCode::SegmentOrder,
            g.payload_at(2),
        );
        let mut g = f.clone();
        g.chunks.swap(2, 3);
        b.invalid_file("x-segorder-swapped", "segments 1 and 2 swapped", &["R-SEG-1"], &g, ErrorCode::SegmentOrder, g.payload_at(2));
        let mut g = f.clone();
        let mut extra = clip.segs[2].clone();
        extra.first = 25;
        extra.rows = 1;
        extra.cells.truncate(1);
        g.chunks.insert(4, Chunk::new(SEGM, extra.payload(&clip.head)));
        b.invalid_file(
            "x-segorder-past-end",
            "an extra segment with first_frame 25 = n, after all frames",
            &["R-SEG-1"],
            &g,
            ErrorCode::SegmentOrder,
            g.payload_at(4),
        );
        let one = Clip { head: head_basic(1, 6, 0, 8, 8), skel: None, segs: vec![] };
        let mut g = one.file();
        let mut s = clip.segs[0].clone();
        s.rows = 0;
        s.cells.clear();
        g.chunks.insert(1, Chunk::new(SEGM, s.payload(&one.head)));
        b.invalid_file(
            "x-segorder-one-frame",
            "a SEGM (first_frame 1) in a file with n = 1",
            &["R-SEG-1", "R-HEAD-5"],
            &g,
            ErrorCode::SegmentOrder,
            g.payload_at(1),
        );
    }
    // BAD_ROW_COUNT (R-SEG-2)
    seg(b, "x-rows-short", "row_count 7 for a full segment of n_d = 8", &["R-SEG-2"], 1, &|p| set_u16(p, 4, 7), ErrorCode::BadRowCount, 4);
    seg(b, "x-rows-zero", "row_count 0", &["R-SEG-2"], 1, &|p| set_u16(p, 4, 0), ErrorCode::BadRowCount, 4);
    {
        let head = head_basic(30, 6, 0, 8, 8);
        let segs = gen_segments(&head, 3, |_| dense(12));
        let short = Clip { head, skel: None, segs };
        let mut g = short.file();
        set_u16(&mut g.chunks[4].payload, 4, 8);
        b.invalid_file(
            "x-rows-last-full",
            "the short last segment (5 rows) claims 8 rows",
            &["R-SEG-2", "R-STREAM-1"],
            &g,
            ErrorCode::BadRowCount,
            g.payload_at(4) + 4,
        );
    }
    // UNKNOWN_CODING_MODE (R-SEG-3)
    // (Mode 3 is defined since SIB 1.4: a dense segment saying 3 is x-tablelen-pfx-dense-as-mode-3.)
    seg(b, "x-mode-4", "coding mode 4 (the first value SIB 1.4 leaves undefined)", &["R-SEG-3"], 2, &|p| p[6] = 4, ErrorCode::UnknownCodingMode, 6);
    seg(
        b,
        "x-tablelen-pred-dense-as-mode-2",
        "a dense segment (table_len 16) whose mode byte says 2: a 1.1 reader rejects it with BAD_TABLE_LEN (a 1.0 reader said UNKNOWN_CODING_MODE)",
        &["R-PRED-1", "R-SEG-3", "R-ORDER-7"],
        2,
        &|p| p[6] = 2,
        ErrorCode::BadTableLen,
        8,
    );
    seg(b, "x-mode-255", "coding mode 255", &["R-SEG-3"], 1, &|p| p[6] = 255, ErrorCode::UnknownCodingMode, 6);
    // flags (R-SEG-4)
    seg(b, "x-field-flags-bit1", "segment flags bit 1 set", &["R-SEG-4"], 1, &|p| p[7] = 2, ErrorCode::BadField, 7);
    seg(b, "x-field-flags-high", "segment flags 0x81 (anchor plus reserved bit 7)", &["R-SEG-4"], 3, &|p| p[7] = 0x81, ErrorCode::BadField, 7);
    // BAD_TABLE_LEN (R-SEG-5)
    seg(b, "x-tablelen-257", "table_len 257 with b = 8", &["R-SEG-5"], 1, &|p| set_u32(p, 8, 257), ErrorCode::BadTableLen, 8);
    seg(
        b,
        "x-tablelen-huge",
        "table_len 0xFFFFFFFF (must not be used to size anything)",
        &["R-SEG-5", "R-LIMIT-1"],
        1,
        &|p| set_u32(p, 8, u32::MAX),
        ErrorCode::BadTableLen,
        8,
    );
    {
        let head = head_basic(9, 3, 0, 4, 1);
        let segs = gen_segments(&head, 8, |_| dense(2));
        let mut g = Clip { head, skel: None, segs }.file();
        set_u32(&mut g.chunks[1].payload, 8, 3);
        b.invalid_file("x-tablelen-b1", "table_len 3 with b = 1", &["R-SEG-5"], &g, ErrorCode::BadTableLen, g.payload_at(1) + 8);
    }
    // BAD_LENGTH (R-SEG-10, R-SEG-12)
    seg(b, "x-length-segm-short", "a SEGM payload of 11 bytes", &["R-SEG-10"], 1, &|p| p.truncate(11), ErrorCode::BadLength, 0);
    seg(b, "x-length-dense-long", "a dense payload one byte longer than its fields say", &["R-SEG-10"], 1, &|p| p.push(0), ErrorCode::BadLength, 0);
    seg(
        b,
        "x-length-dense-short",
        "a dense payload one byte shorter than its fields say",
        &["R-SEG-10"],
        2,
        &|p| {
            p.pop();
        },
        ErrorCode::BadLength,
        0,
    );
    seg(
        b,
        "x-length-dense-table-len",
        "table_len one larger than the table written (so rows are one entry short): BAD_LENGTH before any value is read",
        &["R-SEG-10", "R-ORDER-7"],
        1,
        &|p| set_u32(p, 8, 17),
        ErrorCode::BadLength,
        0,
    );
    {
        let mut g = f.clone();
        let p = &mut g.chunks[1].payload;
        p[7] = 1; // claims an anchor that is not there
        b.invalid_file(
            "x-length-dense-anchor-flag",
            "anchor flag set without anchor bytes",
            &["R-SEG-10", "R-SEG-4"],
            &g,
            ErrorCode::BadLength,
            f.payload_at(1),
        );
    }
    let sp = base_sparse();
    let sf = sp.file();
    let sparse_seg = |b: &mut Builder, name: &str, what: &str, cl: &[&str], i: usize, edit: &dyn Fn(&mut Vec<u8>), code: ErrorCode, off: u64| {
        let mut g = sf.clone();
        edit(&mut g.chunks[i].payload);
        b.invalid_file(name, what, cl, &g, code, sf.payload_at(i) + off);
    };
    let s0 = &sp.segs[0];
    let data0 = s0.data_at();
    sparse_seg(
        b,
        "x-length-sparse-trailing",
        "a sparse payload with one byte after its last row",
        &["R-SEG-12"],
        1,
        &|p| p.push(0),
        ErrorCode::BadLength,
        sf.chunks[1].payload.len() as u64,
    );
    sparse_seg(
        b,
        "x-length-sparse-row-past-end",
        "the last sparse row runs past the payload end (last byte cut)",
        &["R-SEG-12"],
        2,
        &|p| {
            p.pop();
        },
        ErrorCode::BadLength,
        0,
    );
    sparse_seg(
        b,
        "x-length-sparse-minimum",
        "a sparse payload too short to hold even one mask byte per row (checked before the rows)",
        &["R-SEG-12"],
        1,
        &|p| p.truncate(data0 + 7),
        ErrorCode::BadLength,
        0,
    );
    {
        // NaN anchor in a payload too short for its rows' masks: the minimum
        // length is checked first (before the anchor).
        let mut c = sp.clone();
        c.segs[0].anchor = Some(c.pose_before(0));
        c.segs[0].flags = 1;
        let mut g = c.file();
        let p = &mut g.chunks[1].payload;
        set_f32(p, 12, f32::NAN);
        let keep = c.segs[0].data_at() + 3;
        p.truncate(keep);
        b.invalid_file(
            "x-length-sparse-minimum-nan-anchor",
            "an anchored sparse segment too short for its masks whose anchor holds a NaN: BAD_LENGTH (checked once table_len is read), not NON_FINITE",
            &["R-SEG-12", "R-SEG-6", "R-ORDER-7"],
            &g,
            ErrorCode::BadLength,
            g.payload_at(1),
        );
    }
    {
        // The last row of a segment gets every mask bit set: it now claims more
        // values than the payload holds.
        let (i, seg) =
            sp.segs.iter().enumerate().find(|(_, s)| s.cells.last().is_some_and(|r| r.contains(&Cell::Drop))).expect("a last row with a dropped value");
        let last = seg.cells.last().expect("rows");
        let value_bytes: usize = last.iter().enumerate().filter(|(_, c)| **c != Cell::Drop).map(|(j, _)| if j < 2 { 4 } else { 1 }).sum();
        let mut g = sf.clone();
        let p = &mut g.chunks[1 + i].payload;
        let mask_at = p.len() - value_bytes - 1;
        p[mask_at] = 0x3F;
        b.invalid_file(
            "x-length-sparse-mask-overrun",
            "the last row's mask has every bit set although fewer values follow: the row runs past the payload end",
            &["R-SEG-12"],
            &g,
            ErrorCode::BadLength,
            g.payload_at(1 + i),
        );
    }
    // sparse mask padding (R-SEG-11)
    {
        let head = head_basic(21, 11, 3, 10, 12);
        let segs = gen_segments(&head, 13, |_| Plan { sparse: true, anchor: false, table_len: 40, drop: 60 });
        let c = Clip { head, skel: None, segs };
        let mut g = c.file();
        let data = c.segs[0].data_at();
        g.chunks[1].payload[data + 1] |= 0x80; // bit 15 of an 11-bit mask
        b.invalid_file(
            "x-field-row-mask-padding",
            "a sparse row mask (m = 11) with padding bit 15 set (reported at the mask's first byte)",
            &["R-SEG-11"],
            &g,
            ErrorCode::BadField,
            g.payload_at(1) + data as u64,
        );
    }
    {
        // The last row of the first segment: padding bits set and too few bytes.
        let head = head_basic(21, 11, 3, 10, 12);
        let segs = gen_segments(&head, 13, |_| Plan { sparse: true, anchor: false, table_len: 40, drop: 60 });
        let c = Clip { head, skel: None, segs };
        let last = c.segs[0].cells.last().expect("rows");
        let value_bytes: usize = last.iter().enumerate().filter(|(_, c)| **c != Cell::Drop).map(|(j, _)| if j < 3 { 4 } else { 2 }).sum();
        let mut g = c.file();
        let p = &mut g.chunks[1].payload;
        let mask_at = p.len() - value_bytes - 2;
        p[mask_at] = 0xFF;
        p[mask_at + 1] = 0xFF;
        b.invalid_file(
            "x-field-row-mask-padding-overrun",
            "a sparse row mask with padding bits set that also claims more values than the payload holds: the padding (BAD_FIELD at the mask) is reported",
            &["R-SEG-11", "R-SEG-12", "R-ORDER-7"],
            &g,
            ErrorCode::BadField,
            g.payload_at(1) + mask_at as u64,
        );
    }
    // NON_FINITE (R-SEG-6, -7, -8)
    {
        let head = head_basic(25, 6, 2, 8, 8);
        let segs = gen_segments(&head, 40, |s| Plan { sparse: s == 2, anchor: true, table_len: 8, drop: 50 });
        let c = Clip { head, skel: None, segs };
        let g0 = c.file();
        let mut g = g0.clone();
        set_f32(&mut g.chunks[2].payload, 12 + 4 * 3, f32::NAN);
        b.invalid_file(
            "x-nonfinite-anchor",
            "anchor[3] of the second segment is NaN",
            &["R-SEG-6", "R-FINITE-1", "R-STREAM-1"],
            &g,
            ErrorCode::NonFinite,
            g.payload_at(2) + 24,
        );
        let mut g = g0.clone();
        let t = c.segs[1].table_at();
        set_f32(&mut g.chunks[2].payload, t + 4 * 5, f32::NEG_INFINITY);
        b.invalid_file(
            "x-nonfinite-table",
            "table entry 5 of the second segment is -infinity",
            &["R-SEG-7", "R-FINITE-1"],
            &g,
            ErrorCode::NonFinite,
            g.payload_at(2) + (t + 20) as u64,
        );
        let mut g = g0.clone();
        let d = c.segs[0].data_at();
        let row_len = 4 * 2 + 4;
        set_f32(&mut g.chunks[1].payload, d + 3 * row_len + 4, f32::NAN);
        b.invalid_file(
            "x-nonfinite-dense-float",
            "a float column value (row 3, column 1) of a dense segment is NaN",
            &["R-SEG-8", "R-FINITE-1"],
            &g,
            ErrorCode::NonFinite,
            g.payload_at(1) + (d + 3 * row_len + 4) as u64,
        );
        // With F > 0 a dense row's indices follow its floats: the offset of a bad
        // index is counted past them (a decoder that checks indices per row must add
        // the 4F bytes; found by the mutation run, conformance/README.md).
        let mut g = g0.clone();
        let spot = d + 3 * row_len + 4 * 2 + 1;
        g.chunks[1].payload[spot] = c.segs[0].table.len() as u8;
        b.invalid_file(
            "x-index-dense-after-floats",
            "a dense index (row 3, column 3, after the 2 float columns) equal to table_len (8)",
            &["R-SEG-9", "R-SEG-8"],
            &g,
            ErrorCode::IndexOutOfRange,
            g.payload_at(1) + spot as u64,
        );
        // Sparse: find the first row whose column 0 is present.
        let s2 = &c.segs[2];
        let mut q = s2.data_at();
        let mut spot = None;
        for row in &s2.cells {
            q += 1;
            if row[0] != Cell::Drop {
                spot = Some(q);
                break;
            }
            q += row.iter().enumerate().filter(|(_, c)| **c != Cell::Drop).map(|(j, _)| if j < 2 { 4 } else { 1 }).sum::<usize>();
        }
        let spot = spot.expect("some row has column 0");
        let mut g = g0.clone();
        set_f32_bits(&mut g.chunks[3].payload, spot, 0x7F80_0000);
        b.invalid_file(
            "x-nonfinite-sparse-float",
            "a present float column value of a sparse segment is +infinity",
            &["R-SEG-8", "R-FINITE-1", "R-STREAM-1"],
            &g,
            ErrorCode::NonFinite,
            g.payload_at(3) + spot as u64,
        );
    }
    // INDEX_OUT_OF_RANGE (R-SEG-9)
    {
        let d = clip.segs[0].data_at();
        seg(
            b,
            "x-index-dense-equal",
            "a dense index equal to table_len (16)",
            &["R-SEG-9"],
            1,
            &|p| p[d + 6 * 2 + 3] = 16,
            ErrorCode::IndexOutOfRange,
            (d + 15) as u64,
        );
        seg(
            b,
            "x-index-dense-255",
            "a dense index 255 into a 16-entry table",
            &["R-SEG-9"],
            3,
            &|p| p[d + 6 * 7 + 5] = 255,
            ErrorCode::IndexOutOfRange,
            (d + 47) as u64,
        );
        let head = head_basic(76, 4, 0, 75, 12);
        let segs = gen_segments(&head, 5, |_| dense(300));
        let c = Clip { head, skel: None, segs };
        let mut g = c.file();
        let d = c.segs[0].data_at();
        set_u16(&mut g.chunks[1].payload, d + 2 * 5, 300);
        b.invalid_file(
            "x-index-b12",
            "a two-byte index 300 into a 300-entry table (b = 12)",
            &["R-SEG-9"],
            &g,
            ErrorCode::IndexOutOfRange,
            g.payload_at(1) + (d + 10) as u64,
        );
        let mut c2 = clip.clone();
        c2.segs[1].table.clear();
        c2.segs[1].table_len = 0;
        let g = c2.file();
        b.invalid_file(
            "x-index-empty-table",
            "L = 0 while indices are present (every index is out of range)",
            &["R-SEG-9", "R-SEG-5"],
            &g,
            ErrorCode::IndexOutOfRange,
            g.payload_at(2) + 12,
        );
        // Sparse: the first index of the first row that has one.
        let s0 = &sp.segs[0];
        let mut q = s0.data_at();
        let mut spot = None;
        for row in &s0.cells {
            q += 1;
            let floats = row[..2].iter().filter(|c| **c != Cell::Drop).count();
            if row[2..].iter().any(|c| *c != Cell::Drop) {
                spot = Some(q + 4 * floats);
                break;
            }
            q += 4 * floats;
        }
        let spot = spot.expect("an index is present");
        let mut g = sf.clone();
        g.chunks[1].payload[spot] = 8;
        b.invalid_file("x-index-sparse", "a sparse index equal to table_len (8)", &["R-SEG-9"], &g, ErrorCode::IndexOutOfRange, sf.payload_at(1) + spot as u64);
    }
    // OVERFLOW (R-DEC-2)
    {
        let max = f32::MAX;
        let head = Head::new(0, 8, 9, 2, vec![0, 1], 0, 4, vec![0.0, max]);
        let ok = Seg::new(1, 0, None, vec![1.0, -1.0], vec![vec![Cell::I(0), Cell::I(1)]; 4]);
        // MAX + 2^103 is a tie between MAX and 2^128 and rounds to even: infinity.
        let tie = Seg::new(
            5,
            0,
            None,
            vec![2f32.powi(103), 0.0],
            vec![vec![Cell::I(1), Cell::I(1)], vec![Cell::I(1), Cell::I(0)], vec![Cell::I(1), Cell::I(1)], vec![Cell::I(1), Cell::I(1)]],
        );
        let c = Clip { head: head.clone(), skel: None, segs: vec![ok.clone(), tie] };
        assert_eq!(c.frames(), Err(1));
        let g = c.file();
        b.invalid_file(
            "x-overflow-tie",
            "MAX + 2^103 rounds (ties to even) to infinity in the second segment: no frame of that segment may be output",
            &["R-DEC-2", "R-DEC-1", "R-STREAM-1"],
            &g,
            ErrorCode::Overflow,
            g.at(2),
        );
        let back = Seg::new(
            5,
            0,
            None,
            vec![max, -max, 0.0],
            vec![vec![Cell::I(2), Cell::I(0)], vec![Cell::I(2), Cell::I(1)], vec![Cell::I(2), Cell::I(1)], vec![Cell::I(2), Cell::I(2)]],
        );
        let c = Clip { head: head.clone(), skel: None, segs: vec![ok.clone(), back] };
        assert_eq!(c.frames(), Err(1));
        let g = c.file();
        b.invalid_file(
            "x-overflow-mid-segment",
            "a value overflows in the first row of a segment and later rows subtract MAX again: still OVERFLOW (inf stays inf)",
            &["R-DEC-2"],
            &g,
            ErrorCode::Overflow,
            g.at(2),
        );
        // From an all-zero pose: no frame of the overflowing segment may be output
        // even though the pose itself is small and every single step is below 1e38
        // (a decoder that proves "cannot overflow" from a product with |pose|, or
        // from |pose| + rows + max|value|, instead of |pose| + rows x max|value|,
        // skips the check; found by the mutation run).
        let zero = Head::new(0, 8, 9, 2, vec![0, 1], 0, 4, vec![0.0, 0.0]);
        // 9e37 per row: below 1e38 itself, so only the sum over the rows shows the risk.
        let big = Seg::new(1, 0, None, vec![9.0e37, 1.0], vec![vec![Cell::I(0), Cell::I(1)]; 4]);
        let c = Clip { head: zero, skel: None, segs: vec![big] };
        assert_eq!(c.frames(), Err(0));
        let g = c.file();
        b.invalid_file(
            "x-overflow-zero-pose",
            "from an all-zero initial pose the first segment adds 9e37 per row: infinite in its fourth row, so none of its frames may be output",
            &["R-DEC-2", "R-STREAM-1"],
            &g,
            ErrorCode::Overflow,
            g.at(1),
        );
        let mut c =
            Clip { head: head.clone(), skel: None, segs: vec![ok.clone(), Seg::new(5, 0, None, vec![max, 0.0], vec![vec![Cell::I(0), Cell::I(0)]; 4])] };
        c.segs[1].cells[3][1] = Cell::I(2);
        let g = c.file();
        let d = c.segs[1].data_at() + 7;
        b.invalid_file(
            "x-index-after-overflow",
            "a segment that overflows in its first row and has an index out of range in its last: field checks come before decoding, so INDEX_OUT_OF_RANGE",
            &["R-SEG-9", "R-DEC-2", "R-ORDER-7"],
            &g,
            ErrorCode::IndexOutOfRange,
            g.payload_at(2) + d as u64,
        );
        let head3 = Head::new(0, 8, 5, 2, vec![1, 0], 2, 4, vec![-max, 0.0]);
        let neg = Seg::new(
            1,
            1,
            None,
            vec![],
            vec![vec![Cell::Drop, Cell::F(-max)], vec![Cell::F(max), Cell::Drop], vec![Cell::Drop, Cell::F(-max)], vec![Cell::F(-max), Cell::Drop]],
        );
        let c = Clip { head: head3, skel: None, segs: vec![neg] };
        assert_eq!(c.frames(), Err(0));
        let g = c.file();
        b.invalid_file(
            "x-overflow-negative",
            "sparse float columns drive a value to -infinity in the first segment",
            &["R-DEC-2"],
            &g,
            ErrorCode::Overflow,
            g.at(1),
        );
    }
    // --- issue 17
    {
        let head = Head::new(0, 8, 3, 4, vec![0, 1, 2, 3], 0, 2, vec![0.0; 4]);
        let mut seg = Seg::new(1, 1, None, vec![1.0], vec![vec![Cell::I(0); 4]]);
        seg.rows = 2; // row 1 (its mask too) is absent
        let g = Clip { head, skel: None, segs: vec![seg] }.file();
        b.invalid_file(
            "x-length-sparse-mask-past-end",
            "a sparse segment of 2 rows whose payload ends after row 0: row 1's mask is past the end; BAD_LENGTH at the payload, not at the mask",
            &["R-SEG-12", "R-ORDER-7"],
            &g,
            ErrorCode::BadLength,
            g.payload_at(1),
        );
    }
    {
        let head = Head::new(0, 8, 3, 1, vec![0], 0, 2, vec![0.0]);
        let seg = Seg { first: u32::MAX, rows: 7, mode: 0, flags: 0, table_len: 0, anchor: None, table: vec![], cells: vec![], pred: None };
        let g = Clip { head, skel: None, segs: vec![seg] }.file();
        b.invalid_file(
            "x-segorder-beyond-n",
            "first_frame FFFFFFFF (far past n = 3) with row_count 7: SEGMENT_ORDER at first_frame, before row_count",
            &["R-SEG-1", "R-ORDER-7"],
            &g,
            ErrorCode::SegmentOrder,
            g.payload_at(1),
        );
    }
    {
        let head = Head::new(0, 8, 2, 2, vec![0, 1], 0, 1, vec![0.0; 2]);
        let seg = Seg::new(1, 0, Some(vec![0.0, f32::INFINITY]), vec![f32::from_bits(0x7FC0_0000)], vec![vec![Cell::I(0), Cell::I(0)]]);
        let g = Clip { head, skel: None, segs: vec![seg] }.file();
        b.invalid_file(
            "x-nonfinite-anchor-before-table",
            "an anchor holding +inf and a table holding NaN: NON_FINITE at the anchor value (fields in order)",
            &["R-SEG-6", "R-SEG-7", "R-ORDER-7"],
            &g,
            ErrorCode::NonFinite,
            g.payload_at(1) + 12 + 4,
        );
    }
}
