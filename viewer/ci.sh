#!/usr/bin/env bash
# Everything of viewer/ that CI should run, bounded: `bash viewer/ci.sh` from the
# repository root (or anywhere). About 40 s on two cores once the Rust binary is
# built, plus the one-time installs of browser-test.sh.
# - the JS decoder over the whole conformance suite in-process, and the page contract;
# - the same suite through the Rust runner, `sibap conformance run --decoder node ...`
#   (SIBAP=/path/to/sibap to use a built binary; default: `cargo run`, the debug
#   build `cargo test` has just made: the runner only starts node);
# - the page in headless Chromium (installs chromium and playwright-core if missing).
# - `sibap view` on a corpus clip (CMU 35_01 walk, SIB 1.1 predictive, and SIB 1.4
#   mode 3) in the same headless browser checks (needs ../shared/corpus; CI always
#   has it).
set -euo pipefail
cd "$(dirname "$0")/.."
sibap() {
    if [ -n "${SIBAP:-}" ]; then "$SIBAP" "$@"; else cargo run --quiet --bin sibap -- "$@"; fi
}
node --test viewer/test/
sibap conformance run --decoder 'node viewer/sib-decode-cli.js {in} {out}'
bash viewer/browser-test.sh

corpus=../shared/corpus
if [ -f "$corpus/amc/35_01.amc" ]; then
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    sibap encode "$corpus/amc/35_01.amc" --asf "$corpus/amc/35.asf" --predictive -o "$tmp/35_01.sib" >/dev/null
    sibap view "$corpus/amc/35_01.amc" "$tmp/35_01.sib" --asf "$corpus/amc/35.asf" -o "$tmp/35_01-view.html"
    # The same clip in mode 3 (SIB 1.4 prefix codes): the page decodes it in the
    # browser too (its code tables are built with BigInt).
    sibap encode "$corpus/amc/35_01.amc" --asf "$corpus/amc/35.asf" --predictive --prefix-codes -o "$tmp/35_01-pfx.sib" >/dev/null
    sibap view "$corpus/amc/35_01.amc" "$tmp/35_01-pfx.sib" --asf "$corpus/amc/35.asf" -o "$tmp/35_01-pfx-view.html"
    bash viewer/browser-test.sh "$tmp/35_01-view.html" "$tmp/35_01-pfx-view.html"
elif [ "${CI:-}" = true ]; then
    echo "viewer/ci.sh: CI=true but the corpus is missing at $corpus" >&2
    exit 1
else
    echo "viewer/ci.sh: SKIPPED sibap view on a corpus clip: no corpus at $corpus"
fi
