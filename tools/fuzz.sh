#!/usr/bin/env bash
# Runs the cargo-fuzz targets of fuzz/ one after the other, each for SECONDS (default 300), and
# prints the executions each ran and whether it found a crash (docs/fuzzing.md records them).
#   tools/fuzz.sh [SECONDS [TARGET ...]]
# Needs cargo-fuzz (`cargo install cargo-fuzz`). cargo fuzz needs nightly flags; on a stable
# toolchain RUSTC_BOOTSTRAP=1 lets it use them. Seeds come from `--example fuzz_seeds`; the
# corpora grow in fuzz/corpus, full logs go to fuzz/logs, crashes to fuzz/artifacts/<target>.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-300}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(envelope observation grant done scenario positions set_override)
fi
cargo run --release --quiet --example fuzz_seeds fuzz/corpus
export RUSTC_BOOTSTRAP=1
mkdir -p fuzz/logs
status=0
for t in "${targets[@]}"; do
    log="fuzz/logs/$t.log"
    echo "== $t: ${secs} s, $(date -u +%Y-%m-%dT%H:%MZ)"
    if ! cargo fuzz run --fuzz-dir fuzz "$t" -- -max_total_time="$secs" -print_final_stats=1 >"$log" 2>&1; then
        status=1
        echo "$t: FOUND A CRASH (see $log and fuzz/artifacts/$t)"
    fi
    grep -E '^#[0-9]+[[:space:]]+DONE|stat::number_of_executed_units|^SUMMARY|panicked at' "$log" || true
done
exit $status
