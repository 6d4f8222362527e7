#!/usr/bin/env bash
# What mutual TLS with access control costs the default run over Zenoh in virtual time
# (docs/performance.md), side by side: N times (interleaved, so that a change of the machine's
# load hits both), the default scenario open and with `[security] mode = "mtls"` (credentials from
# `teleswarm plan --secure`), both `--no-views`; the medians of their wall times (the command's,
# start to end) and the trace hash of each (they must be equal: the default run's pin).
# Usage: tools/tls_cost.sh [N] (default 5), after `cargo build --release`.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-5}
bin=$PWD/target/release/teleswarm
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
"$bin" plan --hosts 1 --secure "$out/credentials" >/dev/null 2>&1
{ cat config/scenarios/paper.toml; printf '\n[security]\nmode = "mtls"\ncredentials = "credentials"\n'; } >"$out/mtls.toml"
cp config/scenarios/paper.toml "$out/open.toml"
timed() { # mode: runs it, appends its wall seconds to $out/mode.wall and its hash to $out/mode.hash
    /usr/bin/time -f "%e" -o "$out/t" "$bin" run "$out/$1.toml" --transport zenoh --no-views --force \
        --out "$out/run-$1" >/dev/null 2>&1
    cat "$out/t" >>"$out/$1.wall"
    sed -n 's/.*"trace_sha256": *"\([0-9a-f]*\)".*/\1/p' "$out/run-$1/summary.json" >>"$out/$1.hash"
}
for i in $(seq "$n"); do
    timed open
    timed mtls
done
echo "pairs: $n; load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
o=$(median <"$out/open.wall"); m=$(median <"$out/mtls.wall")
echo "wall s: open $(sort -g "$out/open.wall" | tr '\n' ' ')| mtls $(sort -g "$out/mtls.wall" | tr '\n' ' ')"
echo "wall s, medians: open $o, mtls $m = $(echo "$m $o" | awk '{printf "%+.1f", ($1 / $2 - 1) * 100}') %"
echo "trace hashes: open $(sort -u "$out/open.hash" | tr '\n' ' ')| mtls $(sort -u "$out/mtls.hash" | tr '\n' ' ')"
