#!/usr/bin/env bash
# Runs one fuzz target for SECONDS (default 600) at low priority, the way FUZZING.md's numbers
# were taken: grown corpus in fuzz/work/TARGET (gitignored), committed seeds in
# fuzz/corpus/TARGET (read only), log in fuzz/work/TARGET.log, crashes in fuzz/artifacts/.
# Stable toolchain: RUSTC_BOOTSTRAP=1 lets cargo-fuzz pass its -Z flags (ASan works).
set -euo pipefail
target=${1:?usage: fuzz/run.sh TARGET [SECONDS] [extra cargo-fuzz args]}
secs=${2:-600}
shift $(( $# >= 2 ? 2 : 1 ))
cd "$(dirname "$0")"
mkdir -p "work/$target"
RUSTC_BOOTSTRAP=1 nice -n 10 cargo fuzz run -a "$@" "$target" "work/$target" "corpus/$target" -- \
    -max_total_time="$secs" -print_final_stats=1 -rss_limit_mb=2048 -timeout=10 \
    2>&1 | tee "work/$target.log" | grep -E "^(#[0-9]+ +DONE|Done|stat::|==|SUMMARY)|panicked|Test unit written" || true
