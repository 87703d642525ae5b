//! The smallest subject for callgrind: decode one SIB file `REPS` times inside
//! `run_sib`, building nothing but the format crate (no encoder, no research code),
//! so that a change to the decoder is measured in seconds.
//!
//! ```sh
//! cargo build --release -p sibap-decode-cost
//! valgrind --tool=callgrind --toggle-collect='*run_sib*' target/release/sibap-decode-cost FILE.sib 5
//! valgrind --tool=callgrind --toggle-collect='*run_sib*' target/release/sibap-decode-cost --warm FILE.sib 5
//! valgrind --tool=callgrind --toggle-collect='*run_sib*' target/release/sibap-decode-cost --warm --stream FILE.sib 5
//! ```
//!
//! The `.sib` files come from `decode_cost prepare` (`crates/research/benches/callgrind.sh`
//! leaves them in `target/callgrind/CLIP/`). Prints `frames=N values=V reps=R`.

use sibap::{decode_into, read_header, DecoderOptions, Event, StreamDecoder};
use std::hint::black_box;

/// One decode of `bytes` into `out`: with `decode_into`, or (`stream`) with the push
/// decoder, each frame event copied into `out` as a streaming client would.
fn decode_once(bytes: &[u8], out: &mut [f32], stream: bool) {
    if !stream {
        decode_into(black_box(bytes), out, DecoderOptions::default()).expect("valid SIB file");
        return;
    }
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    dec.feed(black_box(bytes), &mut |e| {
        if let Event::Frame { index, values } = e {
            let m = values.len();
            out[index as usize * m..(index as usize + 1) * m].copy_from_slice(values);
        }
    })
    .expect("valid SIB file");
    dec.finish().expect("valid SIB file");
}

#[inline(never)]
fn run_sib(bytes: &[u8], out: &mut [f32], reps: usize, stream: bool) {
    for _ in 0..reps {
        decode_once(bytes, out, stream);
        black_box(&out);
    }
}

/// The `--warm` decode, outside `run_sib` so that callgrind does not count it.
#[inline(never)]
fn warm_up(bytes: &[u8], out: &mut [f32], stream: bool) {
    decode_once(bytes, out, stream);
    out.fill(0.0);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    // `--warm`: one decode before `run_sib`, so that what a process builds once (mode
    // 3's window tables) is not counted.
    // `--stream`: the push decoder's frame events instead of `decode_into`.
    let warm = args.iter().any(|a| a == "--warm");
    let stream = args.iter().any(|a| a == "--stream");
    let args: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let (file, reps) = match &args[..] {
        [file, reps] => (file, reps.parse::<usize>().expect("REPS is a count")),
        _ => {
            eprintln!("usage: sibap-decode-cost [--warm] [--stream] FILE.sib REPS");
            std::process::exit(2)
        }
    };
    let bytes = std::fs::read(file).expect("readable file");
    let h = read_header(&bytes, &Default::default()).expect("SIB header");
    let values = h.frame_count as usize * h.source_dofs as usize;
    let mut out = vec![0f32; values];
    if warm {
        warm_up(&bytes, &mut out, stream);
    }
    run_sib(&bytes, &mut out, reps, stream);
    // FNV-1a of the output's bits: two builds decode alike when these agree.
    let hash = out.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, v| (h ^ v.to_bits() as u64).wrapping_mul(0x100_0000_01b3));
    println!("frames={} values={values} reps={reps} output={hash:016x}", h.frame_count);
}
