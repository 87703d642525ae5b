//! Collecting vectors: the [`Builder`] that checks each vector's name against its
//! expectation as it is added, [`frames_before_error`], and the byte-patching
//! helpers the invalid vectors use.

use crate::writer::{Clip, File};
use crate::{Expect, Vector};
use sibap::conformance::code_token;
use sibap::format::{HEAD, SEGM, SIGNATURE};
use sibap::ErrorCode;

/// Counts frames a streaming decoder outputs before failing at `offset`: frame 0 once
/// `HEAD` is complete, then the rows of every `SEGM` chunk that ends at or before it.
pub fn frames_before_error(bytes: &[u8], offset: u64) -> u32 {
    if bytes.len() < 8 || bytes[..8] != SIGNATURE {
        return 0;
    }
    let (mut at, mut frames, mut first) = (8usize, 0u32, true);
    while bytes.len() - at >= 8 {
        let len = u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes")) as usize;
        let ty = &bytes[at + 4..at + 8];
        let Some(end) = at.checked_add(12 + len) else { break };
        if end > bytes.len() || end as u64 > offset {
            break;
        }
        if first {
            if ty != HEAD {
                break;
            }
            frames = 1;
            first = false;
        } else if ty == SEGM && len >= 6 {
            frames += u16::from_le_bytes([bytes[at + 12], bytes[at + 13]]) as u32;
        }
        at = end;
    }
    frames
}

pub(crate) struct Builder {
    pub(crate) out: Vec<Vector>,
}

pub(crate) fn clauses(c: &[&str]) -> Vec<String> {
    c.iter().map(|s| s.to_string()).collect()
}

impl Builder {
    pub(crate) fn valid(&mut self, name: &str, exercises: &str, cl: &[&str], clip: &Clip) {
        let file = clip.file();
        self.valid_file(name, exercises, cl, clip, &file);
    }
    /// A valid clip written with extra chunks (or otherwise re-arranged) as `file`.
    pub(crate) fn valid_file(&mut self, name: &str, exercises: &str, cl: &[&str], clip: &Clip, file: &File) {
        assert!(name.starts_with("v-"), "valid vector names start with v-");
        let frames = clip.frames().expect("a valid vector does not overflow");
        self.out.push(Vector {
            name: name.into(),
            exercises: exercises.into(),
            clauses: clauses(cl),
            bytes: file.bytes(),
            expect: Expect::Decode { frames, frame_count: clip.head.n, source_dofs: clip.head.src },
            origin: "synthetic".into(),
        });
    }
    pub(crate) fn invalid(&mut self, name: &str, exercises: &str, cl: &[&str], bytes: Vec<u8>, code: ErrorCode, offset: u64) {
        self.invalid_skel(name, exercises, cl, bytes, code, offset, None);
    }
    /// A valid file that is not written from a [`Clip`] (a compact file): its bytes
    /// and the expected `frames` (`n * M` values).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn valid_bytes(&mut self, name: &str, exercises: &str, cl: &[&str], bytes: Vec<u8>, frames: Vec<f32>, n: u32, src: u16) {
        assert!(name.starts_with("v-"), "valid vector names start with v-");
        assert_eq!(frames.len(), n as usize * src as usize, "{name}: n * M expected values");
        self.out.push(Vector {
            name: name.into(),
            exercises: exercises.into(),
            clauses: clauses(cl),
            bytes,
            expect: Expect::Decode { frames, frame_count: n, source_dofs: src },
            origin: "synthetic".into(),
        });
    }
    /// An invalid file whose frames before the error are not counted from SIB chunks
    /// ([`frames_before_error`]) but given (a compact file).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn invalid_counted(&mut self, name: &str, exercises: &str, cl: &[&str], bytes: Vec<u8>, code: ErrorCode, offset: u64, frames_before_error: u32) {
        let token = name.split('-').nth(1).unwrap_or("");
        assert_eq!(token, code_token(code), "vector {name}: name token must match its error code");
        self.out.push(Vector {
            name: name.into(),
            exercises: exercises.into(),
            clauses: clauses(cl),
            bytes,
            expect: Expect::Reject { code, offset, frames_before_error, skel_ignored: None },
            origin: "synthetic".into(),
        });
    }
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn invalid_skel(
        &mut self,
        name: &str,
        exercises: &str,
        cl: &[&str],
        bytes: Vec<u8>,
        code: ErrorCode,
        offset: u64,
        skel_ignored: Option<Vec<f32>>,
    ) {
        let token = name.split('-').nth(1).unwrap_or("");
        assert_eq!(token, code_token(code), "vector {name}: name token must match its error code");
        let frames_before_error = frames_before_error(&bytes, offset);
        self.out.push(Vector {
            name: name.into(),
            exercises: exercises.into(),
            clauses: clauses(cl),
            bytes,
            expect: Expect::Reject { code, offset, frames_before_error, skel_ignored },
            origin: "synthetic".into(),
        });
    }
    pub(crate) fn invalid_file(&mut self, name: &str, exercises: &str, cl: &[&str], file: &File, code: ErrorCode, offset: u64) {
        self.invalid(name, exercises, cl, file.bytes(), code, offset);
    }
}

/// A mask of `ceil(src/8)` bytes with the bits `ks` set (LSB first, like `dof_mask`
/// and `pose_mask`).
pub(crate) fn mask_of(src: usize, ks: &[usize]) -> Vec<u8> {
    let mut m = vec![0u8; src.div_ceil(8)];
    for &k in ks {
        m[k >> 3] |= 1 << (k & 7);
    }
    m
}

pub(crate) fn set_u16(p: &mut [u8], at: usize, v: u16) {
    p[at..at + 2].copy_from_slice(&v.to_le_bytes());
}

pub(crate) fn set_u32(p: &mut [u8], at: usize, v: u32) {
    p[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

pub(crate) fn set_f32(p: &mut [u8], at: usize, v: f32) {
    p[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

pub(crate) fn set_f32_bits(p: &mut [u8], at: usize, bits: u32) {
    p[at..at + 4].copy_from_slice(&bits.to_le_bytes());
}
