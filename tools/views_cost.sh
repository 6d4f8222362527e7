#!/usr/bin/env bash
# What writing report.html and run.mcap costs (docs/performance.md): N pairs of the default run
# in process, one with them and one with --no-views, side by side (interleaved, so that a change
# of load hits both), and the medians of the wall time and of the CPU time (user + sys) of each.
# Usage: tools/views_cost.sh [N] (default 7), after `cargo build --release`.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-7}
bin=./target/release/teleswarm
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
for i in $(seq "$n"); do
    for mode in views no-views; do
        flag=""; [ "$mode" = no-views ] && flag="--no-views"
        # GNU time's format: elapsed wall, user and system CPU seconds.
        /usr/bin/time -f "%e %U %S" -o "$out/t" "$bin" run --transport inproc --out "$out/$mode" --force $flag >/dev/null 2>&1
        read -r wall user sys <"$out/t"
        echo "$wall" >>"$out/$mode.wall"
        echo "$user $sys" | awk '{print $1 + $2}' >>"$out/$mode.cpu"
    done
done
wv=$(median <"$out/views.wall"); wn=$(median <"$out/no-views.wall")
cv=$(median <"$out/views.cpu"); cn=$(median <"$out/no-views.cpu")
echo "runs: $n pairs; load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "wall s, median: with $wv, --no-views $wn, cost $(echo "$wv $wn" | awk '{printf "%.3f s = %.1f %%", $1 - $2, ($1 - $2) / $2 * 100}')"
echo "cpu  s, median: with $cv, --no-views $cn, cost $(echo "$cv $cn" | awk '{printf "%.3f s = %.1f %%", $1 - $2, ($1 - $2) / $2 * 100}')"
ls -l "$out/views/report.html" "$out/views/run.mcap" | awk '{print "size: " $5 " B " $NF}'
