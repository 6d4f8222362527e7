#!/usr/bin/env bash
# What writing report.html and run.mcap costs against the in-process run's time
# (docs/performance.md), side by side: N times (interleaved, so that a change of the machine's
# load hits both), the default run in process without them (`--no-views`), then writing both for
# that run directory (`teleswarm report DIR --mcap`, which does what `run` does after the run);
# the medians of each's wall time and CPU time (user + sys), and their ratio.
# Usage: tools/views_cost.sh [N] (default 7), after `cargo build --release`.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-7}
bin=./target/release/teleswarm
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
timed() { # name, command...: appends its wall and CPU seconds to $out/name.{wall,cpu}
    local name=$1
    shift
    /usr/bin/time -f "%e %U %S" -o "$out/t" "$@" >/dev/null 2>&1
    read -r wall user sys <"$out/t"
    echo "$wall" >>"$out/$name.wall"
    echo "$user $sys" | awk '{print $1 + $2}' >>"$out/$name.cpu"
}
for i in $(seq "$n"); do
    timed run "$bin" run --transport inproc --out "$out/run" --force --no-views
    timed views "$bin" report "$out/run" --mcap
done
echo "pairs: $n; load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
for what in wall cpu; do
    r=$(median <"$out/run.$what"); v=$(median <"$out/views.$what")
    echo "$what s, medians: run (--no-views) $r, report.html + run.mcap $v = $(echo "$v $r" | awk '{printf "%.1f", $1 / $2 * 100}') %"
done
ls -l "$out/run/report.html" "$out/run/run.mcap" | awk '{print "size: " $5 " B " $NF}'
