#!/usr/bin/env bash
# Short, bounded live fuzzing of every target, for CI (called from .ci/run).
#
#   fuzz/ci.sh [seconds-per-target]      (default 20; env FUZZ_SECONDS also works)
#
# Builds all targets once (stable toolchain, no sanitizer), then runs each for the
# given time from its committed seeds and regression inputs. New corpus entries go to
# fuzz/corpus/<target>/ (git-ignored); a crash leaves its input in
# fuzz/artifacts/<target>/ and fails the script, unless its panic message is that of
# a known open bug listed in fuzz/open-bugs.txt (then it is reported, not fatal).
# Total: the build (2-4 min cold on 2 cores, seconds when cached) + 7 x N seconds.
set -euo pipefail
cd "$(dirname "$0")"

SECONDS_PER_TARGET="${1:-${FUZZ_SECONDS:-20}}"
TARGETS=(decode stream_split differential structured encode motion_text compact)
# Each input at most 64 KiB, each execution at most 10 s, at most 2 GiB RSS.
FLAGS=(-max_total_time="$SECONDS_PER_TARGET" -max_len=65536 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1)

if ! command -v cargo-fuzz >/dev/null 2>&1; then
    echo "fuzz/ci.sh: cargo-fuzz is not installed (cargo install cargo-fuzz --locked)" >&2
    exit 1
fi

cargo fuzz build --sanitizer none

# open-bugs.txt lines (comments and blanks dropped): target|file|message
open_bugs() { grep -v '^[[:space:]]*\(#\|$\)' open-bugs.txt 2>/dev/null || true; }

status=0
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
for t in "${TARGETS[@]}"; do
    mkdir -p "corpus/$t" "regressions/$t" "$scratch/$t"
    # The target's seed directories (fuzz/seed-dirs.txt, shared with tests/fuzz_replay.rs).
    read -r -a seeds < <(awk -v t="$t" '$1 == t { $1 = ""; print }' seed-dirs.txt)
    [ "${#seeds[@]}" -gt 0 ] || { echo "fuzz/ci.sh: no seed directories for $t in seed-dirs.txt" >&2; exit 1; }
    # The regression inputs, without those of open bugs (they would stop the run at once).
    for f in "regressions/$t"/*; do
        [ -f "$f" ] || continue
        name="$(basename "$f")"
        if ! open_bugs | grep -qF "$t|$name|"; then cp "$f" "$scratch/$t/"; fi
    done
    # Seed files identical to an open bug's input are left out as well (a generated
    # seed can be one); the seeds are then copied to the scratch directory.
    open_inputs=()
    while IFS='|' read -r bt bf _; do
        if [ "$bt" = "$t" ]; then open_inputs+=("regressions/$t/$bf"); fi
    done < <(open_bugs)
    if [ "${#open_inputs[@]}" -gt 0 ]; then
        mkdir -p "$scratch/$t-seeds"
        for d in "${seeds[@]}"; do
            for f in "$d"/*; do
                [ -f "$f" ] || continue
                skip=""
                for o in "${open_inputs[@]}"; do if cmp -s "$f" "$o"; then skip=1; fi; done
                [ -n "$skip" ] || cp "$f" "$scratch/$t-seeds/$(basename "$d")-$(basename "$f")"
            done
        done
        seeds=("$scratch/$t-seeds")
    fi
    log="corpus/$t.log"
    echo "== fuzz $t for ${SECONDS_PER_TARGET}s"
    # First directory: the (scratch) output corpus; the others are only read.
    if cargo fuzz run "$t" --sanitizer none "corpus/$t" "${seeds[@]}" "$scratch/$t" -- "${FLAGS[@]}" >"$log" 2>&1; then
        grep -E '^stat::(number_of_executed_units|average_exec_per_sec|peak_rss_mb)|^Done ' "$log" || true
        continue
    fi
    message="$(grep -A1 "panicked at" "$log" | sed -n 2p || true)"
    known=""
    while IFS='|' read -r bt _ bmsg; do
        if [ "$bt" = "$t" ] && [ -n "$bmsg" ] && [[ "$message" == *"$bmsg"* ]]; then known="$bmsg"; fi
    done < <(open_bugs)
    if [ -n "$known" ]; then
        echo "fuzz/ci.sh: target $t hit the known open bug \"$known\" (fuzz/open-bugs.txt); not a failure"
    else
        status=1
        echo "fuzz/ci.sh: target $t FAILED: ${message:-see the log}; the input is in fuzz/artifacts/$t/" >&2
        tail -n 40 "$log" >&2
    fi
done
exit "$status"
