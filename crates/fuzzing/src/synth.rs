//! Arbitrary *valid* SIB models, built from unstructured bytes.
//!
//! Used by the property tests (proptest supplies the bytes), the `structured` fuzz
//! target (libFuzzer supplies them) and the fuzz seeds ([`crate::golden_files`]).
//! Every model this returns must pass [`SibFile::write`]; values stay small so sums
//! never overflow. Segments are dense, sparse or predictive, mode 2 (SIB 1.1, rANS)
//! or mode 3 (SIB 1.4, prefix codes): arbitrary column codings (every step code,
//! predictor and model, model 0 included), float columns, and residuals from 0 up to
//! escapes of 23 raw bits; mode-3 columns are also often mostly or wholly zero, so
//! that their streams hold runs of every length.

use arbitrary::{Result, Unstructured};

use sibap::format::{FileHeader, Profile};
use sibap::model::{AncillaryChunk, Segment, SegmentBody, SibFile};
use sibap::predictive::{ColumnCoding, Predictor, ResidualCoder, MAX_ABS_RESIDUAL, MODEL_COUNT};
use sibap::skel::{Channel, ChannelKind, Convention, EulerOrder, Joint, Skeleton};
use sibap::FrameRate;

fn small_f32(u: &mut Unstructured<'_>) -> Result<f32> {
    Ok(match u.int_in_range(0u8..=15)? {
        0 => -0.0,
        1 => 0.0,
        // Subnormal and tiny values exercise exact IEEE addition.
        2 => f32::from_bits(u.int_in_range(1u32..=0x007F_FFFF)?),
        _ => u.int_in_range(-32768i32..=32767)? as f32 / 64.0,
    })
}

fn f32s(u: &mut Unstructured<'_>, count: usize) -> Result<Vec<f32>> {
    (0..count).map(|_| small_f32(u)).collect()
}

/// A valid model of at most a few kilobytes.
pub fn arbitrary_file(u: &mut Unstructured<'_>) -> Result<SibFile> {
    file_with(u, None)
}

/// A valid model like [`arbitrary_file`]'s whose segments are all predictive: three
/// in four coded with `coder`, the others with the other coder (so a file can switch
/// between mode 2 and mode 3). The base of [`crate::gen`]'s stream faults.
pub fn arbitrary_predictive_file(u: &mut Unstructured<'_>, coder: ResidualCoder) -> Result<SibFile> {
    file_with(u, Some(coder))
}

/// [`arbitrary_file`] (`predictive` `None`) or [`arbitrary_predictive_file`].
fn file_with(u: &mut Unstructured<'_>, predictive: Option<ResidualCoder>) -> Result<SibFile> {
    let profile = if u.ratio(1, 6)? { Profile::Mpeg4Bap } else { Profile::Generic };
    let source_dofs: u16 = u.int_in_range(1..=14)?;
    let mut order: Vec<u16> = (0..source_dofs).filter(|_| u.ratio(3, 4).unwrap_or(true)).collect();
    // Shuffle: the column order is any permutation of the coded set.
    for i in (1..order.len()).rev() {
        let j = u.int_in_range(0..=i)?;
        order.swap(i, j);
    }
    // SIB 1.3 sorted columns (R-HEAD-16): the order is then the coded set's own.
    let columns_sorted = u.ratio(1, 4)?;
    if columns_sorted {
        order.sort_unstable();
    }
    let m = order.len();
    let fdf: u16 = u.int_in_range(0..=m as u16)?;
    let index_bits: u8 = if u.ratio(3, 4)? { 8 } else { u.int_in_range(1..=16)? };
    let frame_count: u32 = u.int_in_range(1..=40)?;
    let segment_frames: u16 = u.int_in_range(1..=(frame_count as u16 + 2))?;
    let header = FileHeader {
        version_minor: if u.ratio(1, 8)? { u.arbitrary()? } else { 0 },
        profile,
        columns_sorted,
        pose_masked: false,
        index_bits,
        frame_rate: FrameRate::new(u.int_in_range(1..=240)?, u.int_in_range(1..=1001)?),
        frame_count,
        source_dofs,
        fdf,
        segment_frames,
        column_order: order,
        initial_pose: f32s(u, source_dofs as usize)?,
    };
    let (f, mask_len) = (fdf as usize, m.div_ceil(8));
    let mut segments = Vec::new();
    for s in 0..header.segment_count() {
        let rows = header.rows_of_segment(s);
        // A quarter of the segments are mode 2, as before mode 3 existed, and an eighth
        // mode 3: mode 3 takes its share from modes 0 and 1, so mode 2 is exercised as
        // often as it was. (An input that has run out draws 0: mode 2, as before.)
        let coder = match predictive {
            None => match u.int_in_range(0u8..=7)? {
                0 | 1 => Some(ResidualCoder::Rans),
                2 => Some(ResidualCoder::Prefix),
                _ => None,
            },
            Some(main) if u.ratio(3, 4)? => Some(main),
            Some(ResidualCoder::Rans) => Some(ResidualCoder::Prefix),
            Some(ResidualCoder::Prefix) => Some(ResidualCoder::Rans),
        };
        let predictive = coder.is_some();
        let max_len = if predictive { 0 } else { (1usize << index_bits).min(24) };
        let table_len = u.int_in_range(0..=max_len)?;
        let table = f32s(u, table_len)?;
        let anchor = if u.ratio(1, 3)? { Some(f32s(u, m)?) } else { None };
        if let Some(coder) = coder {
            let body = arbitrary_predictive(u, rows, m, f, coder)?;
            segments.push(Segment { first_frame: 1 + (s * segment_frames as usize) as u32, rows: rows as u16, anchor, table, body });
            continue;
        }
        let index = |u: &mut Unstructured<'_>| -> Result<u16> { Ok(u.int_in_range(0..=table_len.saturating_sub(1))? as u16) };
        // Dense needs an entry for every index column; fall back to sparse without.
        let dense = u.ratio(1, 2)? && (table_len > 0 || f == m);
        let body = if dense {
            let floats = f32s(u, rows * f)?;
            let indices = (0..rows * (m - f)).map(|_| index(u)).collect::<Result<_>>()?;
            SegmentBody::Dense { floats, indices }
        } else {
            let mut masks = vec![0u8; rows * mask_len];
            let (mut floats, mut indices) = (Vec::new(), Vec::new());
            for r in 0..rows {
                for j in 0..m {
                    let can = j < f || table_len > 0;
                    if can && u.ratio(1, 2)? {
                        masks[r * mask_len + j / 8] |= 1 << (j % 8);
                        if j < f {
                            floats.push(small_f32(u)?);
                        } else {
                            indices.push(index(u)?);
                        }
                    }
                }
            }
            SegmentBody::Sparse { masks, floats, indices }
        };
        segments.push(Segment { first_frame: 1 + (s * segment_frames as usize) as u32, rows: rows as u16, anchor, table, body });
    }
    let skeleton = if u.ratio(1, 2)? { Some(arbitrary_skeleton(u, source_dofs as usize)?) } else { None };
    let mut ancillary = Vec::new();
    for _ in 0..u.int_in_range(0..=2)? {
        let mut ty = [0u8; 4];
        ty[0] = u.int_in_range(b'a'..=b'z')?;
        for b in &mut ty[1..] {
            *b = if u.arbitrary()? { u.int_in_range(b'a'..=b'z')? } else { u.int_in_range(b'A'..=b'Z')? };
        }
        if &ty == b"skel" {
            ty[3] = b'x';
        }
        let len = u.int_in_range(0..=16)?;
        let data = u.bytes(len)?.to_vec();
        ancillary.push(AncillaryChunk { after_segments: u.int_in_range(0..=segments.len())?, chunk_type: ty, data });
    }
    // The canonical writer emits ancillary chunks by position; keep the model in that order.
    ancillary.sort_by_key(|a| a.after_segments);
    Ok(SibFile { header, skeleton, segments, ancillary })
}

/// A predictive body (mode 2 or 3, as `coder` says): `rows` rows of `m` coded
/// columns, the first `f` floats.
fn arbitrary_predictive(u: &mut Unstructured<'_>, rows: usize, m: usize, f: usize, coder: ResidualCoder) -> Result<SegmentBody> {
    let columns = (f..m)
        .map(|_| {
            Ok(ColumnCoding {
                step_code: u.arbitrary()?,
                predictor: *u.choose(&Predictor::ALL)?,
                model: if u.ratio(1, 5)? { 0 } else { u.int_in_range(1..=(MODEL_COUNT - 1) as u8)? },
            })
        })
        .collect::<Result<Vec<_>>>()?;
    // Mode 3 codes runs of 2, 4, 8 and 16 zeros with symbols of their own, and a run
    // is cut at the column's last row ([R-PFX-2]): besides ordinary residuals (where
    // runs are short), some columns are mostly zeros (long runs between rare values)
    // or all zeros (runs of 16 and the binary digits of the rest). Mode 2 keeps the
    // residuals it always had.
    #[derive(Clone, Copy, PartialEq)]
    enum Zeros {
        Ordinary,
        Sparse,
        All,
    }
    let zeros: Vec<Zeros> = match coder {
        ResidualCoder::Rans => vec![Zeros::Ordinary; columns.len()],
        ResidualCoder::Prefix => {
            columns.iter().map(|_| Ok(*u.choose(&[Zeros::Ordinary, Zeros::Ordinary, Zeros::Sparse, Zeros::All])?)).collect::<Result<_>>()?
        }
    };
    let floats = f32s(u, rows * f)?;
    let mut residuals = Vec::with_capacity(rows * columns.len());
    for _ in 0..rows {
        for (c, z) in columns.iter().zip(&zeros) {
            residuals.push(match (c.model, z) {
                (0, _) | (_, Zeros::All) => 0,
                (_, Zeros::Sparse) if !u.ratio(1, 10)? => 0,
                _ => arbitrary_residual(u)?,
            });
        }
    }
    Ok(SegmentBody::Predictive { columns, floats, residuals, coder })
}

/// A residual: mostly 0 and small, sometimes a direct value up to 15, a short
/// escape, or an escape of any class up to `MAX_ABS_RESIDUAL` (raw bits over 16).
fn arbitrary_residual(u: &mut Unstructured<'_>) -> Result<i32> {
    Ok(match u.int_in_range(0u8..=15)? {
        0..=5 => 0,
        6..=10 => u.int_in_range(-3..=3)?,
        11 | 12 => u.int_in_range(-15..=15)?,
        13 => u.int_in_range(-300..=300)?,
        _ => {
            let l = u.int_in_range(4u32..=23)?;
            let a = ((1u32 << l) + u.int_in_range(0..=(1u32 << l) - 1)?).min(MAX_ABS_RESIDUAL) as i32;
            if u.arbitrary()? {
                -a
            } else {
                a
            }
        }
    })
}

fn arbitrary_skeleton(u: &mut Unstructured<'_>, source_dofs: usize) -> Result<(Skeleton, Vec<u8>)> {
    let joints_n = u.int_in_range(1..=5)?;
    let mut next_dof = 0usize;
    let mut joints = Vec::new();
    for i in 0..joints_n {
        let mut channels = Vec::new();
        // One channel per kind per joint (R-SKEL-6).
        let mut kinds = ChannelKind::ALL.to_vec();
        for _ in 0..u.int_in_range(0..=3)? {
            if next_dof < source_dofs {
                let k = u.int_in_range(0..=kinds.len() - 1)?;
                channels.push(Channel { kind: kinds.remove(k), dof: next_dof });
                next_dof += 1;
            }
        }
        joints.push(Joint {
            name: format!("j{i}"),
            parent: if i == 0 { None } else { Some(u.int_in_range(0..=i - 1)?) },
            offset: [small_f32(u)?, small_f32(u)?, small_f32(u)?],
            axis: [0.0; 3],
            axis_order: *u.choose(&EulerOrder::ALL)?,
            channels,
            end_site: if u.arbitrary()? { Some([0.0, 1.0, 0.0]) } else { None },
        });
    }
    let levels = (0..joints_n).map(|i| (i as u8 + 1).min(5)).collect();
    let convention = if u.arbitrary()? { Convention::Bvh } else { Convention::Acclaim };
    Ok((Skeleton { convention, joints, cm_per_unit: if u.arbitrary()? { Some(2.54) } else { None }, degrees: u.arbitrary()? }, levels))
}

// ---------------------------------------------------------------------------------
// Hostile shapes (issue 16): the worst cases of SIB 1.1 mode 2 and deep skeletons.

/// The largest decoded size [`arbitrary_hostile_file`] declares: a quarter of the
/// comparing targets' `max_decoded_bytes` (`crate::compare_limits`), so that every
/// file it builds is valid under them and an execution (a dozen full decodes) stays
/// short. (The seeds `seeds/sib/hostile-*` go up to 16 MiB.)
pub const HOSTILE_DECODED_BYTES: usize = 1 << 20;

/// The largest decoded size [`arbitrary_hostile_prefix_file`] declares: half the
/// comparing targets' `max_decoded_bytes`. Above [`HOSTILE_DECODED_BYTES`] because
/// the decoders cache the first 1 MiB of a segment's residuals
/// (`sibap::predictive::RESIDUAL_CACHE_BYTES`) and decode the rows after it again
/// from positions the checking pass left, in mode 3 a bit position and the zeros
/// still due of a run that straddles the cache's end: only a segment of more than
/// 1 MiB of residuals reaches that.
pub const HOSTILE_PREFIX_DECODED_BYTES: usize = 2 << 20;

/// The largest joint count [`arbitrary_deep_skeleton`] builds: the joint limit of
/// `Limits::small()`, which the comparing targets use (a count equal to the limit
/// passes, spec [R-LIMIT-1]).
pub const HOSTILE_MAX_JOINTS: usize = 300;

/// A log-uniform size in `1..=max`: mostly small, now and then as large as allowed,
/// so that an execution stays fast on average.
fn log_size(u: &mut Unstructured<'_>, max: usize) -> Result<usize> {
    let max = max.max(1);
    let top = usize::BITS - max.leading_zeros(); // bits of max
    let b = u.int_in_range(0..=top)?;
    let hi = if b >= usize::BITS { usize::MAX } else { (1usize << b).saturating_sub(1) };
    let lo = if b == 0 { 1 } else { 1usize << (b - 1) };
    u.int_in_range(lo.min(max)..=hi.clamp(1, max))
}

/// A valid SIB 1.1 model of a hostile shape: many rows × many columns in predictive
/// segments (up to `M = 300` source DOFs, all coded, and up to `4·n·M` =
/// [`HOSTILE_DECODED_BYTES`]), most columns on model 0 (a tiny file declaring a huge
/// matrix), others whose stream is all zeros (the rANS decoder runs for every
/// residual, the stream is a few words) or full of long escapes (up to
/// `MAX_ABS_RESIDUAL`, 23 raw bits); one segment of all the rows or many short ones;
/// anchors; and a skeleton that is often a deep chain up to [`HOSTILE_MAX_JOINTS`].
/// Every segment is mode 2 ([`arbitrary_hostile_prefix_file`] builds the mode-3
/// shapes); the bytes it reads are those it read before mode 3 existed, so a
/// committed input (`fuzz/regressions/structured/`) still builds the same file.
pub fn arbitrary_hostile_file(u: &mut Unstructured<'_>) -> Result<SibFile> {
    hostile_file(u, false)
}

/// The hostile shapes of [`arbitrary_hostile_file`] in SIB 1.4 mode 3 (prefix
/// codes): the same shapes up to [`HOSTILE_PREFIX_DECODED_BYTES`], model 0, all-zero columns (runs of 16 zeros, a few bits
/// per 16 residuals, runs that straddle the decoders' residual cache), the longest
/// escapes (a code and 23 raw bits), and one more shape, columns of runs of 13 to 16
/// or 30 to 32 zeros between values ±1 (every run symbol and every binary digit of a
/// run's rest, runs ending at a column's last row). One file in four mixes in mode-2
/// segments, so a reader switches coders between segments.
pub fn arbitrary_hostile_prefix_file(u: &mut Unstructured<'_>) -> Result<SibFile> {
    hostile_file(u, true)
}

/// [`arbitrary_hostile_file`] (`prefix` false: every draw as it always was) or
/// [`arbitrary_hostile_prefix_file`]; every draw for mode 3 alone is made only when
/// `prefix` is true.
fn hostile_file(u: &mut Unstructured<'_>, prefix: bool) -> Result<SibFile> {
    let source_dofs = log_size(u, 300)? as u16;
    let m = source_dofs as usize;
    let mut order: Vec<u16> = (0..source_dofs).collect();
    if u.arbitrary()? {
        order.reverse();
    }
    let fdf: u16 = u.int_in_range(0..=m.min(2) as u16)?;
    let max_bytes = if prefix { HOSTILE_PREFIX_DECODED_BYTES } else { HOSTILE_DECODED_BYTES };
    let max_frames = (max_bytes / (4 * m)).clamp(2, 1 << 16);
    let frame_count = 1 + log_size(u, max_frames - 1)? as u32;
    let segment_frames: u16 =
        if u.ratio(2, 3)? { (frame_count - 1).clamp(1, u16::MAX as u32) as u16 } else { log_size(u, frame_count as usize)?.min(u16::MAX as usize) as u16 };
    let header = FileHeader {
        // [ENC-3]: 1.4 for a file with a mode-3 segment.
        version_minor: if prefix { 4 } else { 1 },
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(u.int_in_range(1..=240)?, 1),
        frame_count,
        source_dofs,
        fdf,
        segment_frames,
        column_order: order,
        initial_pose: f32s(u, m)?,
    };
    let f = fdf as usize;
    // The shape of every segment's columns: all on model 0, all-zero streams, long
    // escapes, or a mix of the three with ordinary residuals.
    #[derive(Clone, Copy, PartialEq)]
    enum Kind {
        Zero,
        AllZeroStream,
        LongEscape,
        Mixed,
        /// Mode 3 only: a value ±1 every `period` rows of a column, zeros between.
        Runs,
    }
    let mut kind = if prefix {
        *u.choose(&[Kind::Zero, Kind::AllZeroStream, Kind::AllZeroStream, Kind::LongEscape, Kind::Mixed, Kind::Runs])?
    } else {
        *u.choose(&[Kind::Zero, Kind::Zero, Kind::AllZeroStream, Kind::LongEscape, Kind::Mixed])?
    };
    // Every chunk within the 1 MiB of `Limits::small()`: coded residuals (up to ~30
    // bits each for the longest escapes in mode 2, a code of up to 15 bits and 23 raw
    // bits in mode 3) only up to 2^17 per file; above that, the streams code zeros
    // (at most a few bits each, or a few bits per run of 16 in mode 3).
    if matches!(kind, Kind::LongEscape | Kind::Mixed) && (frame_count as usize - 1) * (m - f) > 1 << 17 {
        kind = Kind::AllZeroStream;
    }
    // Runs of 13-16 and 30-32 zeros: run symbols of every length and rests of every
    // binary digit (a period of 16 codes runs of 15 = 8 + 4 + 2 + 1). At most ~4 bits per
    // residual with these periods, so no size guard is needed.
    let period = if kind == Kind::Runs { *u.choose(&[14usize, 15, 16, 17, 31, 32, 33])? } else { 0 };
    // Mode 3: one file in four mixes in mode-2 segments.
    let mixed = prefix && u.ratio(1, 4)?;
    let mut segments = Vec::new();
    for s in 0..header.segment_count() {
        let rows = header.rows_of_segment(s);
        let anchor = if u.ratio(1, 4)? { Some(f32s(u, m)?) } else { None };
        let mut columns = Vec::with_capacity(m - f);
        for _ in f..m {
            let model = match kind {
                Kind::Zero => 0,
                Kind::AllZeroStream | Kind::LongEscape | Kind::Runs => u.int_in_range(1..=(MODEL_COUNT - 1) as u8)?,
                Kind::Mixed => {
                    if u.ratio(1, 2)? {
                        0
                    } else {
                        u.int_in_range(1..=(MODEL_COUNT - 1) as u8)?
                    }
                }
            };
            columns.push(ColumnCoding { step_code: u.arbitrary()?, predictor: *u.choose(&Predictor::ALL)?, model });
        }
        let floats = f32s(u, rows * f).or_else(|_| Ok::<_, arbitrary::Error>(vec![0.0; rows * f]))?;
        let mut residuals = Vec::with_capacity(rows * columns.len());
        let sign = u.arbitrary::<bool>().unwrap_or(false);
        // (The first segment is always mode 3, so a mode-3 shape has mode 3.)
        let coder = if !prefix || (mixed && s > 0 && u.arbitrary::<bool>().unwrap_or(false)) { ResidualCoder::Rans } else { ResidualCoder::Prefix };
        for t in 0..rows {
            for (j, c) in columns.iter().enumerate() {
                residuals.push(match (c.model, kind) {
                    (0, _) | (_, Kind::AllZeroStream) => 0,
                    // Shifted by the column, so the runs end at every row offset.
                    (_, Kind::Runs) => match (t + j) % period {
                        0 if sign => -1,
                        0 => 1,
                        _ => 0,
                    },
                    // The longest escape (E = 23), alternating in sign.
                    (_, Kind::LongEscape) => {
                        let a = MAX_ABS_RESIDUAL as i32;
                        if (t + j) % 2 == sign as usize {
                            -a
                        } else {
                            a
                        }
                    }
                    _ => arbitrary_residual(u).unwrap_or(0),
                });
            }
        }
        segments.push(Segment {
            first_frame: 1 + (s * segment_frames as usize) as u32,
            rows: rows as u16,
            anchor,
            table: Vec::new(),
            body: SegmentBody::Predictive { columns, floats, residuals, coder },
        });
    }
    let skeleton = if u.ratio(2, 3).unwrap_or(false) { Some(arbitrary_deep_skeleton(u, m)?) } else { None };
    Ok(SibFile { header, skeleton, segments, ancillary: Vec::new() })
}

/// A skeleton of up to [`HOSTILE_MAX_JOINTS`] joints, mostly one long parent chain
/// (each joint the child of the one before: depth = joint count), otherwise a
/// chain with branches; channels on the first joints until the `source_dofs` run out.
pub fn arbitrary_deep_skeleton(u: &mut Unstructured<'_>, source_dofs: usize) -> Result<(Skeleton, Vec<u8>)> {
    let joints_n = if u.ratio(1, 3)? { HOSTILE_MAX_JOINTS } else { log_size(u, HOSTILE_MAX_JOINTS)? };
    let chain = u.ratio(3, 4)?;
    let mut next_dof = 0usize;
    let mut joints = Vec::with_capacity(joints_n);
    for i in 0..joints_n {
        let mut channels = Vec::new();
        if next_dof < source_dofs {
            channels.push(Channel { kind: ChannelKind::ALL[3 + i % 3], dof: next_dof });
            next_dof += 1;
        }
        let parent = match i {
            0 => None,
            _ if chain => Some(i - 1),
            _ => Some(u.int_in_range(i.saturating_sub(4)..=i - 1).unwrap_or(i - 1)),
        };
        joints.push(Joint {
            name: format!("j{i}"),
            parent,
            offset: [0.0, small_f32(u).unwrap_or(1.0), 0.0],
            axis: [0.0; 3],
            axis_order: EulerOrder::ALL[i % EulerOrder::ALL.len()],
            channels,
            end_site: if i + 1 == joints_n { Some([0.0, 1.0, 0.0]) } else { None },
        });
    }
    let levels = (0..joints_n).map(|i| (i as u8).min(4) + 1).collect();
    let convention = if u.arbitrary()? { Convention::Bvh } else { Convention::Acclaim };
    Ok((Skeleton { convention, joints, cm_per_unit: Some(2.54), degrees: true }, levels))
}
