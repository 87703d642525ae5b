//! The `sibap` command line tool end to end (moved from crates/encoder/tests/predictive.rs, which tests the library).

use sibap::{decode, DecoderOptions};

fn sibap() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_sibap"))
}

#[test]
fn cli_demo_and_encode_write_predictive_files() {
    let dir = tempfile::tempdir().unwrap();
    let out_file = dir.path().join("demo.sib");
    let o = sibap().args(["demo", "--predictive", "--max-def-cm", "1.5", "-o", out_file.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    for word in ["predictive (SIB 1.1 mode 2)", "DEF <= 1.5", "1 predictive", "bit-identical"] {
        assert!(text.contains(word), "missing `{word}` in:\n{text}");
    }
    let bytes = std::fs::read(&out_file).unwrap();
    assert!(text.contains(&format!("size      {} bytes", bytes.len())), "{text}");
    let d = decode(&bytes, DecoderOptions::default()).unwrap();
    // SIB 1.1, or 1.3 when the encoder sorted the columns, 1.2 when it only masked
    // the initial pose. The demo walk's 40-odd coded DOFs are sorted (80-odd bytes).
    assert!(d.header.columns_sorted);
    assert_eq!(d.header.version_minor, 3);
    // Options that mean nothing for predictive segments are refused, in one line.
    for bad in [&["demo", "--predictive", "--max-ratio", "1"][..], &["demo", "--predictive", "--fdf", "3"], &["demo", "--predictive", "--bits", "4"]] {
        let o = sibap().args(bad).output().unwrap();
        assert!(!o.status.success(), "{bad:?} should fail");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("--predictive") || err.contains("--bits"), "{bad:?}: {err}");
    }
}
