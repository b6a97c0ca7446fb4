#!/usr/bin/env bash
# Fuzz one target with AFL++ for a while: crates/fuzz/afl/run.sh TARGET SECONDS [JOBS]
# Builds the instrumented binaries (cargo-afl from crates.io: `cargo install cargo-afl`), starts from
# the target's corpus under crates/fuzz/corpus/, and writes AFL's output (queue, crashes, stats) to
# target/afl/TARGET. Crashes found are listed at the end; a new one belongs in the corpus once fixed.
set -euo pipefail
cd "$(dirname "$0")"
target=${1:?target: shard, chunk, manifest, gen_config, gen_args, level_options or reset_to_state}
seconds=${2:-600}
jobs=${3:-1}
cargo afl build --release --quiet --bin "$target"
out=../../../target/afl/$target
seeds=../../../target/afl/$target-seeds
mkdir -p "$out" "$seeds"
# A former hang (hang-*) now takes its whole rejection budget, over AFL's per-input limit: the
# corpus test replays it, AFL starts without it.
find ../corpus/"$target" -type f ! -name 'hang-*' -exec cp {} "$seeds"/ \;
export AFL_SKIP_CPUFREQ=1 AFL_NO_UI=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 AFL_NO_AFFINITY=1
bin=target/release/$target
for j in $(seq 2 "$jobs"); do
    cargo afl fuzz -S "s$j" -V "$seconds" -i "$seeds" -o "$out" "$bin" > "$out/s$j.log" 2>&1 &
done
cargo afl fuzz -M main -V "$seconds" -i "$seeds" -o "$out" "$bin" > "$out/main.log" 2>&1 || true
wait
# Each fuzzed process leaves its scratch folder (a persistent-mode process is restarted often).
rm -rf "${TMPDIR:-/tmp}"/nlgoals-fuzz-*
for d in "$out"/*/; do
    [ -f "$d/fuzzer_stats" ] || continue
    grep -E "^(execs_done|run_time|saved_crashes|saved_hangs|corpus_count|bitmap_cvg) " "$d/fuzzer_stats" | tr -s ' ' | paste -sd' ' | sed "s|^|$(basename "$d"): |"
done
ls "$out"/*/crashes/id* 2>/dev/null || echo "no crashes"
