#!/usr/bin/env bash
# The suite's power: cargo-mutants over the reference decoder and validator, with
# the conformance suite (crates/suite-check) as the only test command.
#
#   bash conformance/mutants.sh [OUT_DIR] [extra cargo-mutants args, e.g. --shard 0/4]
#   SIBAP_MUTANTS_FILES="src/predictive.rs src/format.rs" bash conformance/mutants.sh OUT
#
# Installs cargo-mutants if it is missing. About 40 minutes with -j 2 on a two-core
# machine (~1,050 mutants, ~4 s each after two first builds of ~2.5 min). The score
# and every survivor's explanation are in conformance/README.md, "Mutation score".
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/mutants}
shift || true
command -v cargo-mutants >/dev/null || cargo install cargo-mutants --locked --version 27.1.0
mkdir -p "$out"
# --baseline skip: cargo-mutants' baseline would build the mutated package's own
# tests (the whole workspace's dev-dependencies); the suite's tests pass on the
# unmutated tree in `cargo test --workspace`. The first build of each job then
# needs the long build timeout.
# The files mutated: the decoder and the validator, unless SIBAP_MUTANTS_FILES names
# others (space-separated), e.g. "src/predictive.rs src/format.rs".
files=()
for f in ${SIBAP_MUTANTS_FILES:-src/decoder.rs src/validator.rs}; do files+=(-f "$f"); done
exec cargo mutants \
  "${files[@]}" \
  --test-package sibap-suite-check \
  --baseline skip --timeout 60 --build-timeout 600 -j 2 \
  -o "$out" "$@"
