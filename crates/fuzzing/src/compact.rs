//! Target `compact`: the compact container's reader and writer (`sibap::compact`,
//! spec 14, SIB 1.5).
//!
//! Every input is checked twice: as given, and with the compact magic put in front
//! (when it does not begin with it) and its last 4 bytes replaced by the CRC-32 of
//! the rest (appended when it is shorter than 9 bytes), so that the fuzzer gets past
//! the one checksum to the fields. Properties:
//! - no panic; every error offset is at most the input's length; the first three
//!   rules of the compact layer give their exact code and offset (magic, length, CRC);
//! - `decode_events` ends as `decode` does: the same frames, or the same code and offset;
//! - an accepted file expands (`expand`) to at most `expansion_bound(len)` bytes, which
//!   `sibap::decode` decodes to the same frames; the model of the expansion written
//!   again (`write`, `Streams::Keep` and `Streams::Smallest`) decodes to them too;
//! - `compact_offsets` maps every expansion offset inside the input;
//! - with the counting allocator: `decode` peaks within its output plus the streaming
//!   bound of the expansion ([`MemoryBound`]) and 32 bytes of offset map per input
//!   byte; a refused input within the largest output the limits allow.
//!
//! (The `differential` target compares this reader with the model's own,
//! `SibFile::read_compact`.)

use crate::{alloc, bits, compare_limits, key, MemoryBound};
use sibap::compact::{self, Streams, CRC_BYTES, MAGIC, MIN_FILE_BYTES};
use sibap::{DecoderOptions, ErrorCode, Event, Limits, SibFile};

/// The `compact` target's check.
pub fn compact(data: &[u8]) {
    check(data);
    let fixed = with_magic_and_crc(data);
    if fixed != data {
        check(&fixed);
    }
}

type Outcome = Result<Vec<u32>, (ErrorCode, u64)>;

/// `data` with the magic in front (if it does not begin with it) and a correct CRC-32
/// in its last 4 bytes.
fn with_magic_and_crc(data: &[u8]) -> Vec<u8> {
    let mut v = if compact::is_compact(data) { data.to_vec() } else { [&MAGIC[..], data].concat() };
    if v.len() >= MIN_FILE_BYTES {
        v.truncate(v.len() - CRC_BYTES);
    }
    let crc = crc32fast::hash(&v);
    v.extend_from_slice(&crc.to_le_bytes());
    v
}

/// The heap a refused input may take: the largest output the limits allow, the
/// streaming bound of the largest expansion, and the offset map.
fn refused_bound(len: usize, limits: &Limits) -> usize {
    limits.max_decoded_bytes as usize
        + 8 * compact::expansion_bound(len)
        + alloc::PER_DOF * limits.max_source_dofs as usize
        + sibap::predictive::RESIDUAL_CACHE_BYTES
        + alloc::CONSTANT
        + 32 * len
}

fn within<T>(what: &str, bound: usize, peak: Option<usize>, out: T) -> T {
    if let Some(peak) = peak {
        assert!(peak <= bound, "{what} peaks at {peak} bytes of heap, over its bound of {bound} bytes");
    }
    out
}

fn check(bytes: &[u8]) {
    let limits = compare_limits();
    let opts = DecoderOptions::default().with_limits(limits);
    let len = bytes.len() as u64;

    let (peak, decoded) = alloc::peak_of(|| compact::decode(bytes, opts));
    let outcome: Outcome = decoded.as_ref().map(|d| bits(&d.frames)).map_err(key);

    // The compact layer's first rules (spec 14.1, 14.3): magic, length, CRC.
    if !compact::is_compact(bytes) {
        let want = if MAGIC.starts_with(bytes) { (ErrorCode::Truncated, len) } else { (ErrorCode::BadSignature, 0) };
        assert_eq!(outcome.as_ref().err(), Some(&want), "not a compact file");
    } else if bytes.len() < MIN_FILE_BYTES {
        assert_eq!(outcome.as_ref().err(), Some(&(ErrorCode::Truncated, len)), "shorter than {MIN_FILE_BYTES} bytes");
    } else {
        let end = bytes.len() - CRC_BYTES;
        let crc_ok = crc32fast::hash(&bytes[..end]).to_le_bytes() == bytes[end..];
        if !crc_ok {
            assert_eq!(outcome.as_ref().err(), Some(&(ErrorCode::BadCrc, end as u64)), "a wrong CRC");
        } else if let Err(e) = &outcome {
            assert_ne!(e.0, ErrorCode::BadCrc, "a right CRC refused: {e:?}");
        }
    }
    if let Err((_, offset)) = &outcome {
        assert!(*offset <= len, "error offset {offset} past the input's {len} bytes: {outcome:?}");
    }

    // Push-style decoding ends the same way.
    let mut pushed = Vec::new();
    let events = compact::decode_events(bytes, opts, &mut |e| {
        if let Event::Frame { values, .. } = e {
            pushed.extend(values.iter().map(|v| v.to_bits()));
        }
    });
    let events: Outcome = events.map(|()| pushed).map_err(|e| key(&e));
    assert_eq!(events, outcome, "decode_events and decode disagree");

    let frames = match outcome {
        Ok(frames) => frames,
        Err(_) => {
            within("a refused compact::decode", refused_bound(bytes.len(), &limits), peak, ());
            if let Err(e) = compact::expand(bytes, &limits) {
                assert!(e.offset <= len, "expand: error offset {} past the input's {len} bytes", e.offset);
            }
            return;
        }
    };

    // The expansion: bounded, valid, the same frames.
    let expanded = compact::expand(bytes, &limits).unwrap_or_else(|e| panic!("decode accepts, expand refuses: {e}"));
    let bound = compact::expansion_bound(bytes.len());
    assert!(expanded.len() <= bound, "expansion of {} bytes over expansion_bound({len}) = {bound}", expanded.len());
    within("compact::decode", MemoryBound::of(&expanded, &limits).whole() + 32 * bytes.len(), peak, ());
    let direct = sibap::decode(&expanded, opts).unwrap_or_else(|e| panic!("the expansion does not decode: {e}"));
    assert_eq!(bits(&direct.frames), frames, "the expansion decodes to other frames");
    let n = expanded.len() as u64;
    for (o, m) in [0, n / 2, n.saturating_sub(1), n].iter().zip(compact::compact_offsets(bytes, &[0, n / 2, n.saturating_sub(1), n])) {
        assert!(m <= len, "compact_offsets maps expansion offset {o} to {m}, past the input's {len} bytes");
    }

    // Written again from the expansion's model: the same frames.
    let model = SibFile::read(&expanded, &limits).unwrap_or_else(|e| panic!("SibFile::read refuses the expansion: {e}"));
    for streams in [Streams::Keep, Streams::Smallest] {
        let again = compact::write(&model, streams).unwrap_or_else(|e| panic!("compact::write({streams:?}) of a valid model: {e}"));
        let re = compact::decode(&again.bytes, opts).unwrap_or_else(|e| panic!("compact::write({streams:?}) wrote a file that does not decode: {e}"));
        assert_eq!(bits(&re.frames), frames, "compact::write({streams:?}) changed the frames");
    }
}
