//! Recovery through the caller's buffer: [`decode_into`] reports the lost frame
//! ranges, and fills the buffer, exactly as the whole-buffer [`decode`] does, for
//! every damage a single flipped byte or a truncation can do to an anchored file.

use sibap::{decode, decode_into, DecoderOptions, Recovery};

fn vector(name: &str) -> Vec<u8> {
    std::fs::read(format!("{}/conformance/vectors/{name}.sib", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Both entry points on one damaged file: same frames, same lost ranges, same error.
fn same_outcome(bytes: &[u8], recovery: Recovery, what: &str) -> bool {
    let opts = DecoderOptions::default().with_recovery(recovery);
    let whole = decode(bytes, opts);
    let Ok(h) = sibap::read_header(bytes, &opts.limits) else {
        assert!(whole.is_err(), "{what}: decode accepts a file whose header is refused");
        return false;
    };
    let mut buf = vec![f32::NAN; h.frame_count as usize * h.source_dofs as usize];
    let into = decode_into(bytes, &mut buf, opts);
    match (whole, into) {
        (Ok(d), Ok(i)) => {
            assert!(bits(&d.frames) == bits(&buf), "{what}: the buffers differ");
            assert_eq!(d.lost, i.lost, "{what}: lost ranges");
            assert_eq!(d.stopped_by, i.stopped_by, "{what}: stopped_by");
            assert_eq!(d.header, i.header, "{what}: header");
            assert_eq!(d.lost_frames(), i.lost_frames(), "{what}");
            !d.lost.is_empty()
        }
        (Err(a), Err(sibap::DecodeIntoError::File(b))) => {
            assert_eq!(a, b, "{what}: errors differ");
            false
        }
        (a, b) => panic!("{what}: decode {:?} but decode_into {:?}", a.map(|d| d.lost), b.map(|d| d.lost)),
    }
}

#[test]
fn decode_into_reports_loss_like_decode() {
    let mut lossy = 0;
    for name in ["v-anchor-every", "v-pred-anchor", "v-sparse-basic", "v-dense-b8-basic"] {
        let file = vector(name);
        for recovery in [Recovery::Strict, Recovery::ResumeAtAnchor, Recovery::Salvage] {
            for at in 8..file.len() {
                for mask in [0x01u8, 0x80] {
                    let mut b = file.clone();
                    b[at] ^= mask;
                    lossy += same_outcome(&b, recovery, &format!("{name} byte {at} ^ {mask:#x}, {recovery:?}")) as usize;
                }
            }
            for len in 8..file.len() {
                lossy += same_outcome(&file[..len], recovery, &format!("{name} cut to {len}, {recovery:?}")) as usize;
            }
        }
    }
    // The comparison covered real losses, not only clean decodes and rejections.
    assert!(lossy > 100, "{lossy} damaged files decoded with loss");
}

/// A truncated anchored file under `Salvage` keeps its intact leading segments in
/// the caller's buffer, and says where it stopped.
#[test]
fn salvage_into_keeps_the_leading_segments_of_a_truncated_file() {
    let file = vector("v-anchor-every");
    let full = decode(&file, DecoderOptions::default()).unwrap();
    let h = full.header.clone();
    let m = h.source_dofs as usize;
    let cut = &file[..file.len() - 30];
    let mut buf = vec![0f32; full.frames.len()];
    let r = decode_into(cut, &mut buf, DecoderOptions::default().with_recovery(Recovery::Salvage)).unwrap();
    let stop = r.stopped_by.as_ref().expect("stopped early");
    assert_eq!(stop.code, sibap::ErrorCode::Truncated);
    let first_lost = r.lost[0].start as usize;
    assert!(first_lost > 1 && r.lost.last().unwrap().end == h.frame_count, "{:?}", r.lost);
    assert!(bits(&buf[..first_lost * m]) == bits(&full.frames[..first_lost * m]), "the intact frames are the file's");
    for row in buf[first_lost * m..].chunks(m) {
        assert!(bits(row) == bits(&buf[(first_lost - 1) * m..first_lost * m]), "a lost row repeats the last good frame");
    }
    // Strict mode still refuses it.
    assert!(decode_into(cut, &mut buf, DecoderOptions::default()).is_err());
}
