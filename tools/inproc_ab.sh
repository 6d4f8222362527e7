#!/usr/bin/env bash
# Side by side: the default scenario in process (`run --transport inproc --no-views`, 170 s
# simulated) with two binaries, and the second on one rayon thread, ROUNDS times interleaved.
# Prints each run's own wall_time_s (summary.json) and the medians. docs/performance.md.
#   tools/inproc_ab.sh OLD_BINARY NEW_BINARY [ROUNDS]
set -euo pipefail
old=${1:?usage: tools/inproc_ab.sh OLD_BINARY NEW_BINARY [ROUNDS]}
new=${2:?usage: tools/inproc_ab.sh OLD_BINARY NEW_BINARY [ROUNDS]}
rounds=${3:-5}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
declare -A walls
for _ in $(seq "$rounds"); do
    for v in old new new-1-thread; do
        case $v in
            old) bin=$old; threads= ;;
            new) bin=$new; threads= ;;
            new-1-thread) bin=$new; threads=1 ;;
        esac
        rm -rf "$tmp/run"
        env ${threads:+RAYON_NUM_THREADS=$threads} "$bin" run --transport inproc --no-views --out "$tmp/run" >/dev/null 2>&1
        w=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['wall_time_s'])" "$tmp/run/summary.json")
        walls[$v]="${walls[$v]:-} $w"
    done
done
for v in old new new-1-thread; do
    python3 -c "import sys,statistics as st; w=sorted(map(float,sys.argv[2:])); print(f'{sys.argv[1]:>13}: wall s', ' '.join(f'{x:.2f}' for x in w), f'| median {st.median(w):.2f} = {170/st.median(w):.0f}x real time')" "$v" ${walls[$v]}
done
echo "load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
