#!/usr/bin/env bash
# SIB 1.4's mode 3 (prefix-coded predictive segments) against mode 2 (rANS), measured
# on the same residuals: the file sizes of `sibap encode` and `sibap encode
# --prefix-codes` (same encoder, same bound, so the same frames), and, if valgrind is
# installed, the instructions the reference decoder (`sibap::decode_into`, scalar
# path) spends per decoded value on each, counted by callgrind.
#
#   crates/research/benches/mode3.sh [MOTION ...]   (default: every corpus AMC, BVH and BAP clip)
#
# Extra `sibap encode` options can be given in SIBAP_ENCODE_ARGS (e.g. "--max-def-cm 2").
set -euo pipefail
cd "$(dirname "$0")/../../.."

if [ "$#" -eq 0 ]; then
    set -- ../shared/corpus/amc/*.amc ../shared/corpus/bvh/*.bvh ../shared/corpus/bap/*.bap
fi
cargo build --release -q --bin sibap -p sibap-cli
cargo build --release -q -p sibap-decode-cost
sibap=target/release/sibap
work=target/mode3
mkdir -p "$work"
have_valgrind=$(command -v valgrind >/dev/null && echo 1 || echo 0)

# Instructions (Ir) `decode_into` takes per decoded value (5 decodes). With `--warm`
# as $2, after one decode that is not counted: what a process that has decoded before
# spends (mode 3's codes and window tables are built once per process).
ir_per_value() {
    local out="$work/callgrind.$(basename "$1")${2:-}.out"
    # shellcheck disable=SC2086
    valgrind --tool=callgrind --callgrind-out-file="$out" --toggle-collect='*run_sib*' \
        target/release/sibap-decode-cost ${2:-} "$1" 5 >"$out.txt" 2>/dev/null
    local values ir
    values=$(sed -n 's/.*values=\([0-9]*\).*/\1/p' "$out.txt")
    ir=$(awk '/^(totals|summary):/ { print $2; exit }' "$out")
    awk -v ir="$ir" -v v="$values" 'BEGIN { printf "%.1f", ir / (5 * v) }'
}

printf '%-16s %9s %9s %7s' clip mode2 mode3 ratio
[ "$have_valgrind" = 1 ] && printf ' %10s %10s %10s' 'Ir/v m2' 'Ir/v m3' 'm3 warm'
printf '\n'
ratios=()
for clip in "$@"; do
    name=$(basename -- "$clip")
    name=${name%.*}
    # shellcheck disable=SC2086
    "$sibap" encode "$clip" -o "$work/$name.m2.sib" --force ${SIBAP_ENCODE_ARGS:-} >/dev/null
    # shellcheck disable=SC2086
    "$sibap" encode "$clip" -o "$work/$name.m3.sib" --force --prefix-codes ${SIBAP_ENCODE_ARGS:-} >/dev/null
    a=$(stat -c %s "$work/$name.m2.sib")
    b=$(stat -c %s "$work/$name.m3.sib")
    r=$(awk -v a="$a" -v b="$b" 'BEGIN { printf "%.3f", b / a }')
    ratios+=("$r")
    printf '%-16s %9d %9d %7s' "$name" "$a" "$b" "$r"
    if [ "$have_valgrind" = 1 ]; then
        printf ' %10s %10s %10s' "$(ir_per_value "$work/$name.m2.sib")" "$(ir_per_value "$work/$name.m3.sib")" \
            "$(ir_per_value "$work/$name.m3.sib" --warm)"
    fi
    printf '\n'
done
printf '%s\n' "${ratios[@]}" | sort -n | awk '{ r[NR] = $1 } END { m = (NR % 2) ? r[(NR + 1) / 2] : (r[NR / 2] + r[NR / 2 + 1]) / 2; printf "mode 3 / mode 2: median %.3f, range %s - %s over %d clips\n", m, r[1], r[NR], NR }'
