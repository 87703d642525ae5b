//! Invalid prefix-coded vectors (mode 3, spec 5.4): mode 2's rules on a mode-3
//! segment (table length, minimum length, column codings), the stream length
//! [R-PFX-1], runs past a column's last row [R-PFX-2], streams that run out inside a
//! code, inside raw bits or before a column [R-PFX-3], padding bits and bytes after
//! the stream [R-PFX-4], overflow, and the order of the checks where two faults meet.
//! Each expected offset is worked out from the layout (the bit positions the
//! generator's writer reports) and confirmed by the generator's own reader, which
//! also shows that a reader making the matching [`Reader`] mistake accepts the file.

use crate::builder::{set_f32, set_u32, Builder};
use crate::clips::{base, base_pfx, base_pred_fdf, in_mode_3, small_q};
use crate::prefix::{self, Fail, Item, Reader, Written};
use crate::prefix_valid::{padded, pfx_head};
use crate::rng::Rng;
use crate::writer::{Clip, File, Head, Pred, Seg};
use sibap::ErrorCode;

/// The generator's reader on predictive segment `seg` as written in chunk `i` of
/// `file` (after an edit), with mistake `how`.
fn read_as(file: &File, i: usize, seg: &Seg, how: Reader) -> Result<Vec<i32>, Fail> {
    let p = &file.chunks[i].payload;
    prefix::decode_as(&seg.pred().cols, seg.rows as usize, &p[seg.stream_at()..], how).map(|(q, _)| q)
}

/// The columns of the one-segment clips below: three coded columns and a model-0 one.
const COLS: [[u8; 3]; 4] = [[120, 2, 17], [100, 0, 0], [110, 1, 100], [128, 0, 240]];
const ROWS: usize = 20;

/// A one-segment clip (20 rows, [`COLS`]) whose stream is written from `items` as
/// given, covering the rows or not; the residuals recorded are not used (the vectors
/// made from it are invalid).
fn items_clip(items: &[Vec<Item>]) -> (Clip, Written) {
    let head = pfx_head(ROWS as u32 + 1, 5, vec![3, 1, 0, 4], 0, ROWS as u16, 0xE0);
    let w = prefix::write(&COLS, items);
    let seg = Seg::prefix(1, ROWS as u16, None, Pred { cols: COLS.to_vec(), floats: vec![], q: vec![0; ROWS * COLS.len()], stream: Some(w.bytes.clone()) });
    (Clip { head, skel: None, segs: vec![seg] }, w)
}

/// Valid items for the coded columns of [`COLS`] from `rng` (zeros longest first).
fn draw_items(rng: &mut Rng) -> Vec<Vec<Item>> {
    (0..3).map(|_| prefix::column_items(&(0..ROWS).map(|_| small_q(rng)).collect::<Vec<_>>())).collect()
}

/// Nonzero residuals, to fill rows before a run without merging into it.
fn nonzero(rng: &mut Rng, n: usize) -> Vec<Item> {
    (0..n)
        .map(|_| {
            Item::Q(match small_q(rng) {
                0 => 1,
                v => v,
            })
        })
        .collect()
}

/// The first seed whose items, made by `items`, satisfy `ok` on the written stream.
fn search(seed: u64, items: impl Fn(&mut Rng) -> Vec<Vec<Item>>, ok: impl Fn(&Vec<Vec<Item>>, &Written) -> bool) -> (Clip, Written) {
    (0..5000u64)
        .find_map(|k| {
            let mut rng = Rng::new(seed + k);
            let it = items(&mut rng);
            let (clip, w) = items_clip(&it);
            ok(&it, &w).then_some((clip, w))
        })
        .expect("a seed that gives the wanted layout")
}

pub(crate) fn invalid_prefix(b: &mut Builder) {
    let clip = base_pfx();
    let f = clip.file();
    // Mutate segment chunk `i` of the base prefix-coded clip, CRC recomputed; `off`
    // is relative to the payload.
    let pseg = |b: &mut Builder, name: &str, what: &str, cl: &[&str], i: usize, edit: &dyn Fn(&mut Vec<u8>), code: ErrorCode, off: u64| {
        let mut g = f.clone();
        edit(&mut g.chunks[i].payload);
        b.invalid_file(name, what, cl, &g, code, f.payload_at(i) + off);
    };
    let s0 = clip.segs[0].clone();
    let (cols0, st0) = (s0.data_at(), s0.stream_at());
    assert_eq!((cols0, st0), (12, 12 + 3 * 7), "no anchor, no float: the column block at 12, the stream after it");

    // Mode 2's rules on mode 3: BAD_TABLE_LEN (R-PRED-1), BAD_LENGTH (R-PRED-2),
    // BAD_FIELD (R-PRED-3).
    pseg(
        b,
        "x-tablelen-pfx-1",
        "a prefix-coded segment with table_len 1 (no table bytes follow): mode 3 has no table either",
        &["R-PRED-1"],
        1,
        &|p| set_u32(p, 8, 1),
        ErrorCode::BadTableLen,
        8,
    );
    {
        let d = base();
        let mut g = d.file();
        g.chunks[2].payload[6] = 3;
        b.invalid_file(
            "x-tablelen-pfx-dense-as-mode-3",
            "a dense segment (table_len 16) whose mode byte says 3: a 1.4 reader rejects it with BAD_TABLE_LEN (a 1.3 reader said UNKNOWN_CODING_MODE: it was x-mode-3 before suite version 8)",
            &["R-PRED-1", "R-SEG-3", "R-ORDER-7"],
            &g,
            ErrorCode::BadTableLen,
            g.payload_at(2) + 8,
        );
    }
    pseg(
        b,
        "x-length-pfx-short-columns",
        "a prefix-coded payload that ends inside its column block (below 12 + 3c bytes)",
        &["R-PRED-2"],
        1,
        &|p| p.truncate(12 + 3 * 5 + 1),
        ErrorCode::BadLength,
        0,
    );
    let col = |j: usize| (cols0 + 3 * j) as u64;
    pseg(
        b,
        "x-field-pfx-predictor-3",
        "predictor 3 in column 4 of a prefix-coded segment",
        &["R-PRED-3"],
        1,
        &|p| p[cols0 + 3 * 4 + 1] = 3,
        ErrorCode::BadField,
        col(4) + 1,
    );
    pseg(
        b,
        "x-field-pfx-model-241",
        "model 241 (no code: models are 0..=240 in mode 3 too) in column 2 of the second segment",
        &["R-PRED-3"],
        2,
        &|p| p[cols0 + 3 * 2 + 2] = 241,
        ErrorCode::BadField,
        col(2) + 2,
    );
    pseg(
        b,
        "x-field-pfx-model-before-stream-length",
        "model 241 in the last column and no stream at all (S = 0): the column block comes before the stream length",
        &["R-PRED-3", "R-PFX-1", "R-ORDER-7"],
        1,
        &|p| {
            p[cols0 + 3 * 6 + 2] = 241;
            p.truncate(st0);
        },
        ErrorCode::BadField,
        col(6) + 2,
    );
    {
        let mut g = f.clone();
        let p = &mut g.chunks[3].payload;
        p[cols0 + 3 + 2] = 250;
        p.pop();
        assert_eq!(read_as(&g, 3, &clip.segs[2], Reader::Spec), Err(Fail::Short), "with the model kept, the stream alone is BAD_STREAM");
        b.invalid_file(
            "x-field-pfx-model-before-stream",
            "model 250 in column 1 of the third segment and its stream one byte short (BAD_STREAM on its own): the model's BAD_FIELD is reported",
            &["R-PRED-3", "R-PFX-3", "R-ORDER-7"],
            &g,
            ErrorCode::BadField,
            g.payload_at(3) + col(1) + 2,
        );
    }
    {
        let c = in_mode_3(base_pred_fdf());
        let mut g = c.file();
        let s = &c.segs[0];
        let p = &mut g.chunks[1].payload;
        set_f32(p, s.floats_at() + 4 * 3, f32::NAN);
        p.truncate(s.stream_at());
        b.invalid_file(
            "x-nonfinite-pfx-float-before-stream-length",
            "F = 2, a NaN in the float block (row 1, column 1) and no stream (S = 0) although columns have models: the floats come before the stream length",
            &["R-SEG-8", "R-PFX-1", "R-ORDER-7", "R-FINITE-1"],
            &g,
            ErrorCode::NonFinite,
            g.payload_at(1) + (s.floats_at() + 4 * 3) as u64,
        );
    }

    // BAD_LENGTH: the stream length (R-PFX-1)
    pseg(b, "x-length-pfx-stream-missing", "columns with models but no stream at all (S = 0)", &["R-PFX-1"], 2, &|p| p.truncate(st0), ErrorCode::BadLength, 0);
    {
        let mut c = base_pfx();
        let s1 = c.segs[1].pred_mut();
        for col in &mut s1.cols {
            col[2] = 0;
        }
        s1.q.iter_mut().for_each(|q| *q = 0);
        let mut g = c.file();
        let p = &mut g.chunks[2].payload;
        assert_eq!(p.len(), c.segs[1].stream_at(), "every model 0: no stream");
        p.push(0);
        b.invalid_file(
            "x-length-pfx-stream-without-models",
            "every model of the second segment 0, yet one zero byte of stream follows the column block (S = 1)",
            &["R-PFX-1"],
            &g,
            ErrorCode::BadLength,
            g.payload_at(2),
        );
    }
    {
        // F = m: no predicted column, so "every model is 0" holds and S must be 0.
        let mut head = Head::new(0, 8, 5, 3, vec![2, 0, 1], 3, 4, vec![1.0, 2.0, 3.0]);
        head.minor = 4;
        let seg = Seg::prefix(1, 4, None, Pred { cols: vec![], floats: (0..12).map(|i| i as f32 / 8.0).collect(), q: vec![], stream: Some(vec![0]) });
        let c = Clip { head, skel: None, segs: vec![seg] };
        let g = c.file();
        b.invalid_file(
            "x-length-pfx-no-columns-stream",
            "F = m = 3 (no predicted column, so no model other than 0) and one zero byte after the float block: S must be 0",
            &["R-PFX-1"],
            &g,
            ErrorCode::BadLength,
            g.payload_at(1),
        );
    }

    // BAD_STREAM: runs past the last row (R-PFX-2), at the byte of the run code's first bit.
    {
        // A run of 16 at row 5 of column 2 (the second coded column): 15 rows are left.
        let (c, w) = search(
            0xE1,
            |rng| {
                let mut it = draw_items(rng);
                it[1] = nonzero(rng, 5);
                it[1].push(Item::Run(16));
                it
            },
            |_, w| {
                let (start, code_end, _) = w.at[1][5];
                start / 8 != (code_end - 1) / 8
            },
        );
        let g = c.file();
        let (start, _, _) = w.at[1][5];
        let s = &c.segs[0];
        assert_eq!(read_as(&g, 1, s, Reader::Spec), Err(Fail::RunPastEnd(start / 8)));
        assert!(read_as(&g, 1, s, Reader::ClampsRuns).is_ok(), "a reader that cuts the run at the last row accepts it");
        b.invalid_file(
            "x-stream-pfx-run-16-past-end",
            &format!("a run of 16 zeros at row 5 of a 20-row column (the second coded one), on its last 15 rows; its code starts at bit {} of the byte and ends in the next, so the offset is the byte of its first bit", start % 8),
            &["R-PFX-2"],
            &g,
            ErrorCode::BadStream,
            g.payload_at(1) + (s.stream_at() + start / 8) as u64,
        );
    }
    {
        // A run of 2 at the last row of the first coded column.
        let (c, w) = search(
            0xE2,
            |rng| {
                let mut it = draw_items(rng);
                it[0] = nonzero(rng, ROWS - 1);
                it[0].push(Item::Run(2));
                it
            },
            |_, w| {
                let (start, code_end, _) = w.at[0][ROWS - 1];
                start / 8 != (code_end - 1) / 8
            },
        );
        let g = c.file();
        let (start, _, _) = w.at[0][ROWS - 1];
        let s = &c.segs[0];
        assert_eq!(read_as(&g, 1, s, Reader::Spec), Err(Fail::RunPastEnd(start / 8)));
        assert!(read_as(&g, 1, s, Reader::ClampsRuns).is_ok(), "a reader that cuts the run at the last row accepts it");
        b.invalid_file(
            "x-stream-pfx-run-2-at-last-row",
            "a run of 2 zeros at the last row (row 19 of 20) of the first coded column; its code spans a byte boundary (the offset is the byte of its first bit)",
            &["R-PFX-2"],
            &g,
            ErrorCode::BadStream,
            g.payload_at(1) + (s.stream_at() + start / 8) as u64,
        );
    }
    {
        // A run past the end in the second coded column, and a set padding bit at the
        // end of the stream: items are checked in stream order, so the run is reported.
        let (c, w) = search(
            0xE3,
            |rng| {
                let mut it = draw_items(rng);
                it[1] = nonzero(rng, 17);
                it[1].push(Item::Run(4));
                it
            },
            |_, w| w.padding() > 0,
        );
        let mut g = c.file();
        let s = &c.segs[0];
        let last = g.chunks[1].payload.len() - 1;
        g.chunks[1].payload[last] |= 1;
        let (start, _, _) = w.at[1][17];
        assert_eq!(read_as(&g, 1, s, Reader::Spec), Err(Fail::RunPastEnd(start / 8)));
        assert_eq!(read_as(&g, 1, s, Reader::ClampsRuns), Err(Fail::Padding(w.bytes.len() - 1)), "the padding bit alone is BAD_STREAM too");
        b.invalid_file(
            "x-stream-pfx-run-before-padding",
            "a run of 4 zeros at row 17 of 20 in the second coded column, and the last padding bit of the stream set: the run comes first in stream order and is reported",
            &["R-PFX-2", "R-PFX-4", "R-ORDER-7"],
            &g,
            ErrorCode::BadStream,
            g.payload_at(1) + (s.stream_at() + start / 8) as u64,
        );
    }

    // BAD_STREAM: the stream runs out (R-PFX-3), at the end of the payload.
    {
        // The last item an escape of 20 raw bits whose low 13 bits are 0: without the
        // last byte (which is 0) the stream ends inside the raw bits, and a reader that
        // takes the missing bits as zeros reads the same residuals.
        let (c, w) = search(
            0xE4,
            |rng| {
                let mut it = draw_items(rng);
                let mut last: Vec<Item> = nonzero(rng, ROWS - 1);
                last.push(Item::Q(-((1 << 20) + 0x5A000)));
                it[2] = last;
                it
            },
            |_, _| true,
        );
        let (_, code_end, end) = *w.at[2].last().expect("items");
        assert!(code_end <= 8 * (w.bytes.len() - 1) && end > 8 * (w.bytes.len() - 1), "the cut is inside the raw bits");
        assert_eq!(*w.bytes.last().expect("bytes"), 0);
        let mut g = c.file();
        g.chunks[1].payload.pop();
        let s = &c.segs[0];
        assert_eq!(read_as(&g, 1, s, Reader::Spec), Err(Fail::Short));
        assert_eq!(read_as(&g, 1, s, Reader::ZeroFills).ok(), prefix::decode(&COLS, ROWS, &w.bytes).ok(), "zero-filling reads the same residuals");
        b.invalid_file(
            "x-stream-pfx-short-in-raw",
            "the stream one byte short: it ends inside the 20 raw bits of the last escape (the missing byte was 0, so a decoder reading zeros past the end would accept it)",
            &["R-PFX-3"],
            &g,
            ErrorCode::BadStream,
            g.crc_at(1),
        );
    }
    {
        // The last item a direct residual with a code of 9 or more bits whose bits in
        // the last byte are all 0: without that byte the stream ends inside the code.
        let model = COLS[3][2];
        let long: Vec<usize> = (1..=30).filter(|&s| prefix::lengths(model)[s] >= 9).collect();
        let (c, w) = search(
            0xE5,
            |rng| {
                let mut it = draw_items(rng);
                let mut last = nonzero(rng, ROWS - 1);
                last.push(Item::Q(crate::prefix_valid::q_of_symbol(long[rng.below(long.len())], 0)));
                it[2] = last;
                it
            },
            |_, w| *w.bytes.last().expect("bytes") == 0,
        );
        let (start, code_end, end) = *w.at[2].last().expect("items");
        assert!(code_end == end && start < 8 * (w.bytes.len() - 1), "the cut is inside the code");
        let mut g = c.file();
        g.chunks[1].payload.pop();
        let s = &c.segs[0];
        assert_eq!(read_as(&g, 1, s, Reader::Spec), Err(Fail::Short));
        assert_eq!(read_as(&g, 1, s, Reader::ZeroFills).ok(), prefix::decode(&COLS, ROWS, &w.bytes).ok(), "zero-filling reads the same residuals");
        b.invalid_file(
            "x-stream-pfx-short-in-code",
            &format!("the stream one byte short: it ends inside the {}-bit code of the last residual (the missing byte was 0, so a decoder reading zeros past the end would accept it)", code_end - start),
            &["R-PFX-3"],
            &g,
            ErrorCode::BadStream,
            g.crc_at(1),
        );
    }
    {
        // The stream cut where the second coded column ends, on a byte boundary: the
        // third coded column has no bit at all.
        let (c, w) = search(0xE6, draw_items, |_, w| w.at[1].last().expect("items").2 % 8 == 0);
        let cut = w.at[1].last().expect("items").2 / 8;
        let mut g = c.file();
        let s = &c.segs[0];
        g.chunks[1].payload.truncate(s.stream_at() + cut);
        assert_eq!(read_as(&g, 1, s, Reader::Spec), Err(Fail::Short));
        b.invalid_file(
            "x-stream-pfx-short-next-column",
            "the stream cut exactly where the second coded column's last item ends (a byte boundary): the third coded column needs bits after the last byte",
            &["R-PFX-3"],
            &g,
            ErrorCode::BadStream,
            g.crc_at(1),
        );
    }
    {
        let mut g = f.clone();
        let s2 = &clip.segs[2];
        g.chunks[3].payload.pop();
        assert_eq!(read_as(&g, 3, s2, Reader::Spec), Err(Fail::Short));
        // Only the last item of the last coded column reaches into the lost byte.
        let w = prefix::write(&s2.pred().cols, &prefix::items_of(&s2.pred().cols, 8, &s2.pred().q));
        let cut = 8 * (w.bytes.len() - 1);
        let items: Vec<usize> = w.at.iter().flatten().map(|&(_, _, end)| end).collect();
        assert!(items[..items.len() - 1].iter().all(|&end| end <= cut));
        b.invalid_file(
            "x-stream-pfx-third-segment",
            "the third segment's stream lacks its last byte, needed only for the last item of its last coded column: the stream is checked in full before any frame of the segment is output (17 frames are)",
            &["R-PFX-3", "R-STREAM-1"],
            &g,
            ErrorCode::BadStream,
            g.crc_at(3),
        );
    }

    // BAD_STREAM: padding bits and bytes after the stream (R-PFX-4), at that byte.
    {
        // The base segment with the most padding bits (the first of several).
        let written = |s: &Seg| prefix::write(&s.pred().cols, &prefix::items_of(&s.pred().cols, s.rows as usize, &s.pred().q));
        let k = (0..3).max_by_key(|&k| (written(&clip.segs[k]).padding(), usize::MAX - k)).expect("segments");
        let (s, w) = (&clip.segs[k], written(&clip.segs[k]));
        assert!(w.padding() >= 2, "a base stream with padding bits");
        let mut g = f.clone();
        let at = s.stream_at() + w.bits / 8;
        g.chunks[k + 1].payload[at] |= 0x80 >> (w.bits % 8);
        assert_eq!(read_as(&g, k + 1, s, Reader::Spec), Err(Fail::Padding(w.bits / 8)));
        assert!(read_as(&g, k + 1, s, Reader::IgnoresPadding).is_ok());
        b.invalid_file(
            "x-stream-pfx-padding-bit",
            &format!(
                "the {} segment of v-pfx-basic with the first of the {} padding bits after its last item set",
                ["first", "second", "third"][k],
                w.padding()
            ),
            &["R-PFX-4"],
            &g,
            ErrorCode::BadStream,
            g.payload_at(k + 1) + at as u64,
        );
    }
    let p7 = padded(7);
    let p0 = padded(0);
    {
        let mut g = p7.file();
        let s = &p7.segs[0];
        let last = g.chunks[1].payload.len() - 1;
        g.chunks[1].payload[last] |= 1;
        assert_eq!(read_as(&g, 1, s, Reader::Spec), Err(Fail::Padding(last - s.stream_at())));
        assert!(read_as(&g, 1, s, Reader::IgnoresPadding).is_ok());
        b.invalid_file(
            "x-stream-pfx-padding-last-bit",
            "v-pfx-padding-7 with the last of its 7 padding bits (bit 0 of the stream's last byte) set",
            &["R-PFX-4"],
            &g,
            ErrorCode::BadStream,
            g.payload_at(1) + last as u64,
        );
        g.chunks[1].payload.push(0);
        b.invalid_file(
            "x-stream-pfx-padding-before-trailing",
            "x-stream-pfx-padding-last-bit with a zero byte appended: the padding bits come before the bytes after the stream",
            &["R-PFX-4", "R-ORDER-7"],
            &g,
            ErrorCode::BadStream,
            g.payload_at(1) + last as u64,
        );
    }
    for (name, what, c) in [
        ("x-stream-pfx-trailing-zero", "v-pfx-no-padding (its last code ends on a byte boundary) with a zero byte appended", &p0),
        ("x-stream-pfx-trailing-after-padding", "v-pfx-padding-7 (7 zero padding bits) with a zero byte appended", &p7),
    ] {
        let mut g = c.file();
        let s = &c.segs[0];
        let end = g.chunks[1].payload.len();
        g.chunks[1].payload.push(0);
        assert_eq!(read_as(&g, 1, s, Reader::Spec), Err(Fail::Trailing(end - s.stream_at())));
        assert!(read_as(&g, 1, s, Reader::IgnoresTrailing).is_ok());
        b.invalid_file(name, &format!("{what}: no byte may follow the stream"), &["R-PFX-4"], &g, ErrorCode::BadStream, g.payload_at(1) + end as u64);
    }

    // OVERFLOW (R-DEC-2): only a float column can overflow, as in mode 2.
    {
        let max = f32::MAX;
        let mut head = Head::new(0, 8, 9, 2, vec![0, 1], 1, 4, vec![max, 0.0]);
        head.minor = 4;
        let cols = vec![[128, 2, 1]];
        let ok = Seg::prefix(1, 4, None, Pred { cols: cols.clone(), floats: vec![0.0, -1.0, 1.0, 0.0], q: vec![1, -2, 3, 0], stream: None });
        let bad = Seg::prefix(5, 4, None, Pred { cols, floats: vec![1.0, max, -max, 0.0], q: vec![0, 1, 1, -1], stream: None });
        let c = Clip { head, skel: None, segs: vec![ok, bad] };
        assert_eq!(c.frames(), Err(1));
        let g = c.file();
        b.invalid_file(
            "x-overflow-pfx-float",
            "the float column of the second prefix-coded segment reaches +infinity (MAX + MAX) and stays there although -MAX follows: OVERFLOW, no frame of that segment is output",
            &["R-DEC-2", "R-STREAM-1"],
            &g,
            ErrorCode::Overflow,
            g.at(2),
        );
        let mut g = g.clone();
        let end = g.chunks[2].payload.len();
        g.chunks[2].payload.push(0);
        assert_eq!(read_as(&g, 2, &c.segs[1], Reader::Spec), Err(Fail::Trailing(end - c.segs[1].stream_at())));
        b.invalid_file(
            "x-stream-pfx-before-overflow",
            "the overflowing segment of x-overflow-pfx-float with a zero byte after its stream: the stream rules come before the overflow rule",
            &["R-PFX-4", "R-DEC-2", "R-ORDER-7"],
            &g,
            ErrorCode::BadStream,
            g.payload_at(2) + end as u64,
        );
    }
}
