#!/usr/bin/env bash
# What `--live` costs the default Zenoh run (docs/performance.md): N times, interleaved, the run
# without it, with it and no client, and with it and a client that subscribes to every channel
# (tools/live_client.py); the medians of their wall times, each against the run without.
# Usage: tools/live_cost.sh [N] (default 5), after `cargo build --release`.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-5}
bin=./target/release/teleswarm
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
timed() { # name, command...: appends its wall seconds to $out/name
    local name=$1
    shift
    /usr/bin/time -f "%e" -o "$out/t" "$@" >/dev/null 2>"$out/$name.err"
    cat "$out/t" >>"$out/$name"
}
for i in $(seq "$n"); do
    timed plain "$bin" run --out "$out/run" --force --no-views
    timed live "$bin" run --out "$out/run" --force --no-views --live="127.0.0.1:$(port)"
    addr="127.0.0.1:$(port)"
    python3 tools/live_client.py "$addr" >>"$out/client.json" &
    timed client "$bin" run --out "$out/run" --force --no-views --live="$addr"
    wait
done
echo "runs of each: $n; load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
p=$(median <"$out/plain")
for what in live client; do
    v=$(median <"$out/$what")
    echo "wall s, medians: without --live $p, $what $v (= $(echo "$v $p" | awk '{printf "%+.1f", ($1 / $2 - 1) * 100}') %)"
done
echo "the client's last run: $(tail -n 1 "$out/client.json"); $(grep 'live view:' "$out/client.err" | tail -n 1)"
