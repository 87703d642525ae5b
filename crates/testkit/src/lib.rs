//! Test support shared by the workspace's integration tests.
//!
//! # The corpus
//!
//! The CMU motion-capture corpus lives beside the repository at `../shared/corpus`
//! and is never copied into it. Tests that need it carry
//!
//! ```text
//! #[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
//! ```
//!
//! and call [`corpus`]. Three behaviours:
//! - **present**: they run;
//! - **absent, `CI=true`**: they run and **fail**, naming the path (CI must run them);
//! - **absent elsewhere**: the test crate's build script has set `cfg(corpus_missing)`
//!   (see [`build_script`]), so `cargo test` lists each one as
//!   `... ignored, needs the CMU corpus at ../shared/corpus` where a person sees it,
//!   and the build prints a `warning: the CMU corpus is missing at ...` line.
//!
//! # `SIBAP_CORPUS_DIR`
//!
//! The environment variable `SIBAP_CORPUS_DIR` moves the corpus: a path, relative
//! to the workspace root unless absolute (unset or empty: `../shared/corpus`). The
//! build scripts and [`corpus`] read the same variable ([`CORPUS_DIR_ENV`]) and
//! cargo reruns the build scripts when it changes, so one setting steers both:
//!
//! ```text
//! SIBAP_CORPUS_DIR=/elsewhere/corpus cargo test -p sibap-motion      # a copy elsewhere
//! SIBAP_CORPUS_DIR=/nonexistent cargo test -p sibap-motion           # corpus tests ignored
//! CI=true SIBAP_CORPUS_DIR=/nonexistent cargo test -p sibap-motion   # corpus tests fail
//! ```
//!
//! The last two show what a machine without the corpus does, without touching the
//! shared directory.

use std::path::PathBuf;

pub mod heap;

mod cfg {
    include!("corpus_cfg.rs");
}

/// The environment variable that moves the corpus (see the crate docs).
pub const CORPUS_DIR_ENV: &str = cfg::CORPUS_DIR_ENV;

/// The workspace root (the directory of the top-level `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("the workspace root exists")
}

/// Where the corpus is expected: `$SIBAP_CORPUS_DIR` if set, else `../shared/corpus`
/// beside the workspace root (the same rule as the build scripts').
pub fn corpus_dir() -> PathBuf {
    cfg::corpus_path(&workspace_root())
}

/// Whether the corpus is there (for tools and benches that can do without it; a
/// test that needs it calls [`corpus`] instead).
pub fn corpus_present() -> bool {
    corpus_dir().is_dir()
}

/// The corpus directory. Panics with a message naming the path when it is absent:
/// a test that gets here needs it (outside CI such tests are ignored at build time).
pub fn corpus() -> PathBuf {
    let dir = corpus_dir();
    if dir.is_dir() {
        return dir;
    }
    if cfg::in_ci() {
        panic!(
            "CI=true but the CMU corpus is missing at {}: corpus-dependent tests must run in CI \
             (put the corpus there, or point {CORPUS_DIR_ENV} at it)",
            dir.display()
        );
    }
    panic!(
        "the CMU corpus is missing at {} (this test should have been ignored at build time: does it carry \
         `#[cfg_attr(corpus_missing, ignore = ...)]`, and does its crate's build.rs include corpus_cfg.rs?)",
        dir.display()
    );
}

/// The text of `corpus_cfg.rs`, the body of a test crate's `build.rs`: it sets
/// `cfg(corpus_missing)` when the corpus is absent and `CI` is not `true`, so that
/// corpus tests carry
/// `#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]`.
/// Build scripts `include!("../testkit/src/corpus_cfg.rs")` and call
/// `corpus_cfg(&workspace_root)` rather than depend on this crate (a plain file keeps
/// the build graph small).
pub fn build_script() -> &'static str {
    include_str!("corpus_cfg.rs")
}
