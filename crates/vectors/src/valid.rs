//! The valid SIB 1.0 vectors (`v-...`, modes 0 and 1): dense and sparse segments at
//! several index widths, float columns, mixed modes, segment shapes, anchors, `skel`
//! and ancillary chunks, both profiles, DOF masks, the DOF limit, version_minor, and
//! unused table entries; then the binary32 limit values ([`limit_values`]).

use crate::builder::Builder;
use crate::clips::{base, base_sparse, dense, gen_segments, head_basic, pose, sparse, Plan};
use crate::limits::limit_values;
use crate::rng::Rng;
use crate::skel::{skel_acclaim6, skel_bvh6, skel_payload};
use crate::writer::{Cell, Chunk, Clip, Head, Seg};

pub(crate) fn valid_vectors(b: &mut Builder) {
    b.valid(
        "v-dense-b8-basic",
        "dense segments, b = 8, F = 0, three full segments of n_d = 8 rows, no skel",
        &[
            "R-SIG-1",
            "R-CHUNK-1",
            "R-CHUNK-3",
            "R-ORDER-1",
            "R-HEAD-3",
            "R-HEAD-13",
            "R-SEG-1",
            "R-SEG-2",
            "R-SEG-3",
            "R-SEG-9",
            "R-SEG-10",
            "R-DEC-1",
            "R-STREAM-1",
        ],
        &base(),
    );
    {
        let head = head_basic(30, 6, 0, 8, 8);
        let segs = gen_segments(&head, 3, |_| dense(12));
        b.valid(
            "v-dense-b8-short-last",
            "n - 1 = 29 difference rows in segments of 8, 8, 8 and a short last segment of 5",
            &["R-SEG-1", "R-SEG-2", "R-SEG-10"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(53, 5, 0, 52, 8);
        let segs = gen_segments(&head, 4, |_| dense(256));
        b.valid(
            "v-dense-b8-full-table",
            "b = 8 with a full table of 2^8 entries: index 255 is used",
            &["R-SEG-5", "R-SEG-9"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(76, 4, 0, 75, 12);
        let segs = gen_segments(&head, 5, |_| dense(300));
        b.valid(
            "v-dense-b12",
            "b = 12: two-byte little-endian indices, table of 300 entries (indices above 255 used)",
            &["R-HEAD-3", "R-SEG-5", "R-SEG-9", "R-SEG-10"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(6, 3, 0, 5, 16);
        let segs = gen_segments(&head, 6, |_| dense(5));
        b.valid(
            "v-dense-b16",
            "b = 16 (the widest index), two-byte indices into a short table",
            &["R-HEAD-3", "R-SEG-9", "R-SEG-10"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(129, 4, 0, 128, 9);
        let segs = gen_segments(&head, 7, |_| dense(512));
        b.valid(
            "v-dense-b9-full-table",
            "b = 9 with table_len = 2^9 = 512 exactly (the largest allowed)",
            &["R-SEG-5", "R-SEG-9"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(9, 3, 0, 4, 1);
        let segs = gen_segments(&head, 8, |_| dense(2));
        b.valid(
            "v-dense-b1",
            "b = 1, the narrowest index: tables of 2 entries, one byte per index",
            &["R-HEAD-3", "R-SEG-5"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(17, 6, 2, 8, 8);
        let segs = gen_segments(&head, 9, |_| dense(10));
        b.valid(
            "v-dense-fdf-partial",
            "F = 2 of m = 6: each dense row is two raw f32 values then four indices",
            &["R-HEAD-8", "R-SEG-8", "R-SEG-10"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(17, 5, 5, 8, 8);
        let segs = gen_segments(&head, 10, |_| dense(0));
        b.valid(
            "v-dense-fdf-all",
            "F = m: every coded column is raw f32, tables are empty (L = 0)",
            &["R-HEAD-8", "R-SEG-5", "R-SEG-8", "R-SEG-10"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(25, 6, 0, 8, 8);
        let segs = gen_segments(&head, 11, |_| sparse(8));
        b.valid(
            "v-sparse-basic",
            "sparse segments, F = 0: per row a mask byte, then an index per set bit",
            &["R-SEG-3", "R-SEG-11", "R-SEG-12", "R-DEC-1"],
            &Clip { head, skel: None, segs },
        );
    }
    b.valid(
        "v-sparse-fdf-partial",
        "sparse segments with F = 2: present float columns are raw f32, then indices",
        &["R-SEG-8", "R-SEG-11", "R-SEG-12"],
        &base_sparse(),
    );
    {
        let head = head_basic(17, 4, 4, 8, 8);
        let segs = gen_segments(&head, 12, |_| sparse(0));
        b.valid("v-sparse-fdf-all", "sparse with F = m and L = 0: only raw floats, some dropped", &["R-SEG-8", "R-SEG-12"], &Clip { head, skel: None, segs });
    }
    {
        let head = head_basic(21, 11, 3, 10, 12);
        let segs = gen_segments(&head, 13, |_| Plan { sparse: true, anchor: false, table_len: 40, drop: 60 });
        b.valid(
            "v-sparse-m11-b12",
            "m = 11: two-byte row masks with 5 padding bits; b = 12 two-byte indices; F = 3",
            &["R-SEG-11", "R-SEG-12", "R-SEG-9"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(9, 6, 0, 8, 8);
        let cells = vec![vec![Cell::Drop; 6]; 8];
        let segs = vec![Seg::new(1, 1, None, vec![], cells)];
        b.valid(
            "v-sparse-all-dropped",
            "a sparse segment whose rows drop every value (empty masks, L = 0): frames repeat",
            &["R-SEG-12", "R-DEC-1"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(33, 6, 1, 8, 8);
        let segs = gen_segments(&head, 14, |s| if s % 2 == 0 { dense(9) } else { sparse(9) });
        b.valid("v-mixed-modes", "dense and sparse segments alternate in one file", &["R-SEG-3", "R-SEG-10", "R-SEG-12"], &Clip { head, skel: None, segs });
    }
    {
        let head = head_basic(1, 6, 0, 8, 8);
        b.valid(
            "v-one-frame",
            "n = 1: HEAD, no SEGM, DONE; the output is the initial pose",
            &["R-HEAD-5", "R-ORDER-5"],
            &Clip { head, skel: None, segs: vec![] },
        );
    }
    {
        let head = head_basic(8, 4, 0, 1, 8);
        let segs = gen_segments(&head, 15, |s| if s % 3 == 2 { sparse(3) } else { dense(3) });
        b.valid("v-nd1", "n_d = 1: every segment has one row (7 segments)", &["R-HEAD-9", "R-SEG-1", "R-SEG-2"], &Clip { head, skel: None, segs });
    }
    {
        let head = head_basic(10, 4, 0, 1000, 8);
        let segs = gen_segments(&head, 16, |_| dense(6));
        b.valid("v-nd-longer-than-clip", "n_d = 1000 > n - 1 = 9: a single short segment", &["R-HEAD-9", "R-SEG-2"], &Clip { head, skel: None, segs });
    }
    {
        let head = head_basic(33, 6, 1, 8, 8);
        let segs = gen_segments(&head, 17, |s| Plan { sparse: s % 2 == 1, anchor: true, table_len: 7, drop: 40 });
        b.valid(
            "v-anchor-every",
            "every segment anchored with the pose a decoder holds there (dense and sparse)",
            &["R-SEG-4", "R-SEG-6", "R-SEG-10", "R-SEG-12"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(25, 6, 0, 8, 8);
        let mut segs = gen_segments(&head, 18, |s| Plan { sparse: false, anchor: s == 2, table_len: 8, drop: 0 });
        // An anchor that differs from the pose decoded so far: decoding must use it.
        if let Some(a) = segs[2].anchor.as_mut() {
            a[0] += 10.0;
            a[3] = -0.0;
        }
        b.valid(
            "v-anchor-differs",
            "an anchor that differs from the continuously decoded pose: the decoder must set the pose to it (validator warns, spec 7.1 SHOULD)",
            &["R-SEG-6", "R-DEC-1"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = Head::new(0, 8, 25, 6, (0..6).collect(), 0, 8, pose(6, 99));
        let segs = gen_segments(&head, 19, |_| dense(10));
        let clip = Clip { head, skel: Some(skel_payload(1, 0, 5.644, &skel_acclaim6())), segs };
        b.valid("v-skel-acclaim", "a valid Acclaim skel chunk (degrees, cm_per_unit 5.644) before the segments", &["R-ORDER-3", "R-SKEL-1"], &clip);
    }
    {
        let head = Head::new(0, 8, 13, 6, (0..6).collect(), 3, 6, pose(6, 98));
        let segs = gen_segments(&head, 20, |_| sparse(6));
        let clip = Clip { head, skel: Some(skel_payload(0, 1, 0.0, &skel_bvh6())), segs };
        b.valid("v-skel-bvh", "a valid BVH skel chunk (radians, unknown units, end sites, joints without channels)", &["R-ORDER-3", "R-SKEL-1"], &clip);
    }
    {
        let head = Head::new(0, 8, 9, 6, (0..6).collect(), 0, 8, pose(6, 96));
        let segs = gen_segments(&head, 27, |_| dense(5));
        let clip = Clip { head, skel: Some(skel_payload(0, 0, -0.0, &skel_bvh6())), segs };
        b.valid("v-skel-cm-negative-zero", "skel cm_per_unit -0.0: read as 0 (unknown units), like +0.0", &["R-SKEL-1"], &clip);
    }
    {
        let head = Head::new(0, 8, 1, 6, (0..6).collect(), 0, 8, pose(6, 97));
        let mut joints = skel_acclaim6();
        joints[2].channels.clear(); // source DOF 5 gets no channel
        let clip = Clip { head, skel: Some(skel_payload(1, 0, 1.0, &joints)), segs: vec![] };
        b.valid(
            "v-skel-one-frame",
            "skel in a one-frame file (skel directly before DONE); the skeleton leaves DOF 5 without a channel",
            &["R-ORDER-3", "R-HEAD-5", "R-SKEL-1"],
            &clip,
        );
    }
    {
        let clip = base();
        let mut f = clip.file();
        f.chunks.insert(1, Chunk::new(*b"tEXt", b"comment\0made by the conformance generator".to_vec()));
        f.chunks.insert(3, Chunk::new(*b"zzzz", vec![]));
        f.chunks.insert(5, Chunk::new(*b"vndR", (0..=255).collect()));
        let done = f.chunks.len() - 1;
        f.chunks.insert(done, Chunk::new(*b"padx", vec![0; 3]));
        b.valid_file(
            "v-anc-unknown",
            "unknown ancillary chunks after HEAD, between segments and before DONE (one empty) are skipped",
            &["R-ORDER-4", "R-CHUNK-3"],
            &clip,
            &f,
        );
    }
    {
        let clip = base();
        let mut f = clip.file();
        // Ancillary chunks whose later letters spell known types: still unknown
        // ancillary, skipped, never interpreted (their payloads would be invalid).
        f.chunks.insert(1, Chunk::new(*b"hEAD", vec![2, 0, 0, 0]));
        f.chunks.insert(2, Chunk::new(*b"sKEL", vec![9; 5]));
        f.chunks.insert(3, Chunk::new(*b"skeL", vec![7; 2]));
        f.chunks.insert(5, Chunk::new(*b"sEGM", vec![1, 2, 3]));
        let done = f.chunks.len() - 1;
        f.chunks.insert(done, Chunk::new(*b"dONE", vec![1]));
        b.valid_file(
            "v-anc-case",
            "ancillary chunks hEAD, sKEL, skeL, sEGM, dONE: the case of every letter is part of the type; they are skipped",
            &["R-ORDER-4", "R-CHUNK-5", "R-ORDER-3"],
            &clip,
            &f,
        );
    }
    {
        let clip = Clip { head: base().head, skel: Some(skel_payload(1, 0, 5.644, &skel_acclaim6())), segs: base().segs };
        let mut f = clip.file();
        f.chunks.insert(1, Chunk::new(*b"note", b"before skel".to_vec()));
        b.valid_file("v-anc-before-skel", "an unknown ancillary chunk between HEAD and skel", &["R-ORDER-3", "R-ORDER-4"], &clip, &f);
    }
    {
        // MPEG-4 BAP profile, 296 source DOFs (the largest), 20 coded, in a
        // non-ascending column order.
        let mut rng = Rng::new(42);
        let mut order: Vec<u16> = Vec::new();
        while order.len() < 20 {
            let k = rng.below(296) as u16;
            if !order.contains(&k) {
                order.push(k);
            }
        }
        let head = Head::new(1, 8, 13, 296, order, 0, 6, pose(296, 7));
        let segs = gen_segments(&head, 21, |s| if s == 0 { dense(20) } else { sparse(20) });
        b.valid(
            "v-prof-mpeg4-296",
            "profile 1 (MPEG-4 BAP) with M = 296, the profile's largest, 20 coded DOFs in shuffled order",
            &["R-HEAD-2", "R-HEAD-6", "R-HEAD-11"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let mut head = Head::new(1, 8, 10, 186, (0..186).step_by(5).collect(), 0, 9, pose(186, 8));
        head.num = 25;
        let segs = gen_segments(&head, 22, |_| sparse(30));
        b.valid("v-prof-mpeg4-186", "profile 1 with the 186 body BAPs, every fifth coded, 25 fps", &["R-HEAD-2", "R-HEAD-6"], &Clip { head, skel: None, segs });
    }
    {
        let head = Head::new(0, 8, 17, 10, vec![7, 2, 9, 0], 1, 8, pose(10, 9));
        let segs = gen_segments(&head, 23, |s| if s == 0 { dense(5) } else { sparse(5) });
        b.valid(
            "v-mask-uncoded",
            "M = 10, m = 4 coded in column order 7, 2, 9, 0: the six uncoded DOFs keep their initial value",
            &["R-HEAD-7", "R-HEAD-10", "R-HEAD-11"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = Head::new(0, 8, 9, 5, vec![], 0, 4, pose(5, 10));
        let segs = vec![Seg::new(1, 0, None, vec![], vec![vec![]; 4]), Seg::new(5, 1, None, vec![1.0], vec![vec![]; 4])];
        b.valid(
            "v-mask-none",
            "m = 0 (no coded DOF): a dense segment with empty rows and a sparse one with zero-byte masks; every frame is the initial pose",
            &["R-HEAD-7", "R-SEG-10", "R-SEG-12"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = head_basic(5, 8, 0, 4, 8);
        let segs = gen_segments(&head, 24, |_| sparse(4));
        b.valid("v-mask-m8", "m = 8: a one-byte row mask with no padding bits", &["R-SEG-11", "R-HEAD-10"], &Clip { head, skel: None, segs });
    }
    {
        let src = 1024u16;
        let head = Head::new(0, 8, 2, src, vec![1023, 0], 0, 1, pose(src as usize, 11));
        let segs = vec![Seg::new(1, 0, None, vec![0.5, -0.25], vec![vec![Cell::I(0), Cell::I(1)]])];
        b.valid("v-limit-dofs-1024", "M = 1024, exactly the default max_source_dofs: accepted", &["R-LIMIT-1", "R-HEAD-6"], &Clip { head, skel: None, segs });
    }
    {
        // Segment 0 is dense although most of its values add -0.0 (sparse would be
        // smaller); segment 1 is sparse although nothing is dropped (dense would be).
        let head = head_basic(17, 6, 0, 8, 8);
        let mut rng = Rng::new(77);
        let dense_cells: Vec<Vec<Cell>> = (0..8).map(|r| (0..6).map(|j| Cell::I(u16::from((r + j) % 5 == 0))).collect()).collect();
        let sparse_cells: Vec<Vec<Cell>> = (0..8).map(|_| (0..6).map(|_| Cell::I(rng.below(3) as u16)).collect()).collect();
        let segs = vec![Seg::new(1, 0, None, vec![-0.0, 0.25], dense_cells), Seg::new(9, 1, None, vec![0.5, -0.5, 0.125], sparse_cells)];
        b.valid(
            "v-mode-not-smallest",
            "a dense segment that is mostly -0.0 additions and a sparse segment that drops nothing: valid, but the other mode would be smaller (validator info)",
            &["R-SEG-3", "R-DEC-1"],
            &Clip { head, skel: None, segs },
        );
    }
    limit_values(b);
    {
        let mut head = head_basic(9, 3, 0, 8, 8);
        head.minor = 255;
        head.num = 30000;
        head.den = 1001;
        let segs = gen_segments(&head, 25, |_| dense(4));
        b.valid("v-head-minor-255", "version 1.255 is read as 1.x; rate 30000/1001", &["R-VER-1", "R-HEAD-1", "R-HEAD-4"], &Clip { head, skel: None, segs });
    }
    {
        let head = head_basic(17, 4, 0, 8, 8);
        let mut segs = gen_segments(&head, 26, |_| dense(6));
        // Three entries no index uses (the validator warns: spec 12 SHOULD NOT), one
        // of them a repeated value.
        segs[1].table.extend_from_slice(&[100.0, 200.0, 100.0]);
        segs[1].table_len += 3;
        b.valid(
            "v-table-unused",
            "a table with entries no index uses, one value repeated: valid (the validator warns)",
            &["R-SEG-5", "R-SEG-10"],
            &Clip { head, skel: None, segs },
        );
    }
    // Validator advice edges, found by the mutation run (conformance/README.md,
    // "Mutation score"): each is valid; what the validator says of it is pinned by
    // crates/suite-check's snapshot.
    {
        // b = 12 but every coded column is a float column: no index at all, so
        // W_INDEX_WIDER_THAN_NEEDED does not apply.
        let head = Head::new(0, 12, 9, 3, vec![0, 1, 2], 3, 4, pose(3, 91));
        let cells = |r0: usize| (0..4).map(|r| (0..3).map(|j| Cell::F(0.25 * ((r0 + r) * 3 + j) as f32)).collect()).collect::<Vec<Vec<Cell>>>();
        let segs = vec![Seg::new(1, 0, None, vec![], cells(0)), Seg::new(5, 0, None, vec![], cells(4))];
        b.valid(
            "v-dense-b12-floats-only",
            "b = 12 with F = m: no index is stored, the tables are empty (L = 0)",
            &["R-HEAD-3", "R-SEG-5", "R-SEG-8"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        // Unused entries in the table of an anchored segment: the table starts after
        // the anchor (the warning's offset).
        let head = head_basic(17, 4, 0, 8, 8);
        let mut segs = gen_segments(&head, 27, |_| Plan { sparse: false, anchor: true, table_len: 6, drop: 0 });
        segs[1].table.extend_from_slice(&[100.0, 200.0]);
        segs[1].table_len += 2;
        b.valid(
            "v-table-unused-anchored",
            "an anchored segment whose table has entries no index uses: valid (the validator warns at the table)",
            &["R-SEG-5", "R-SEG-6"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        // Sparse segments that would be smaller dense (one value dropped in eight
        // rows of six): with -0.0 in the table (a dropped index becomes -0.0), with
        // only +0.0 while the dropped value is -0.0 (dense needs one more entry), and
        // with a full table of b = 1 and no zero (dense impossible: no advice).
        let sparse_seg = |table: Vec<f32>, keep: u16| {
            let cells: Vec<Vec<Cell>> = (0..8)
                .map(|r| {
                    (0..6)
                        .map(|j| {
                            if r == 0 && j == 4 {
                                Cell::Drop
                            } else if j == 0 {
                                Cell::F(0.5)
                            } else {
                                Cell::I(((r + j) as u16) % keep)
                            }
                        })
                        .collect()
                })
                .collect();
            Seg::new(1, 1, None, table, cells)
        };
        let mut p = pose(6, 92);
        let head = Head::new(0, 8, 9, 6, (0..6).collect(), 1, 8, p.clone());
        b.valid(
            "v-sparse-dense-smaller",
            "a sparse segment (F = 1) dropping one value (row 0) in 8 rows: dense, with its -0.0 entry for the dropped index, would be smaller (validator info)",
            &["R-SEG-3", "R-SEG-11"],
            &Clip { head, skel: None, segs: vec![sparse_seg(vec![-0.0, 0.5, 0.25], 3)] },
        );
        // The dropped column's pose value is -0.0: +0.0 would turn it into +0.0, so
        // dense needs a -0.0 entry more.
        p[4] = -0.0;
        let head = Head::new(0, 8, 9, 6, (0..6).collect(), 1, 8, p.clone());
        b.valid(
            "v-sparse-dense-pos-zero",
            "as v-sparse-dense-smaller with only +0.0 in the table and the dropped value -0.0: dense needs one more entry, still smaller (validator info)",
            &["R-SEG-3", "R-SEG-11", "R-DEC-1"],
            &Clip { head, skel: None, segs: vec![sparse_seg(vec![0.0, 0.5, 0.25], 3)] },
        );
        // b = 2, three entries and no zero: dense needs a fourth, -0.0, which just
        // fits (2^2): advice, with the entry counted.
        let q = pose(6, 93);
        let head = Head::new(0, 2, 9, 6, (0..6).collect(), 1, 8, q);
        b.valid(
            "v-sparse-dense-entry-fits",
            "as v-sparse-dense-smaller with b = 2 and a table of 3 nonzero entries: dense needs a -0.0 entry, the fourth of 2^2, and is still smaller (validator info)",
            &["R-SEG-3", "R-SEG-5", "R-SEG-11"],
            &Clip { head, skel: None, segs: vec![sparse_seg(vec![0.5, 0.25, 0.125], 3)] },
        );
        // The pose value -0.0 plus a +0.0 entry in row 0 is +0.0, so when row 1 drops
        // that column, dense's +0.0 entry serves and no entry is added (a validator
        // that does not follow the pose, or subtracts, asks for one more).
        let mut z = pose(6, 94);
        z[4] = -0.0;
        let head = Head::new(0, 8, 9, 6, (0..6).collect(), 1, 8, z);
        let cells: Vec<Vec<Cell>> = (0..8)
            .map(|r| {
                (0..6)
                    .map(|j| {
                        if r == 1 && j == 4 {
                            Cell::Drop
                        } else if j == 0 {
                            Cell::F(0.5)
                        } else if r == 0 && j == 4 {
                            Cell::I(0)
                        } else {
                            Cell::I(((r + j) as u16) % 3)
                        }
                    })
                    .collect()
            })
            .collect();
        b.valid(
            "v-sparse-dense-zero-sum",
            "a sparse segment whose dropped value (row 1) follows -0.0 + +0.0 = +0.0 in row 0: dense needs no extra entry (validator info)",
            &["R-SEG-3", "R-SEG-11", "R-DEC-1"],
            &Clip { head, skel: None, segs: vec![Seg::new(1, 1, None, vec![0.0, 0.5, 0.25], cells)] },
        );
        let head = Head::new(0, 1, 9, 6, (0..6).collect(), 1, 8, p);
        b.valid(
            "v-sparse-dense-table-full",
            "as v-sparse-dense-smaller with b = 1 and a full two-entry table without zero: dense would need a third entry, so no advice",
            &["R-SEG-3", "R-SEG-5", "R-SEG-11"],
            &Clip { head, skel: None, segs: vec![sparse_seg(vec![0.5, 0.25], 2)] },
        );
    }
}
