#!/usr/bin/env bash
# The default run over Zenoh twice, side by side: without an observer, then with the project's
# Python reader (docs/examples/decode.py, the example of docs/wire.md) listening for `--observer` and sleeping STALL_MS in
# every sample's callback (0: it decodes everything as fast as it can). Prints both wall times,
# both trace hashes and what the observer heard (docs/performance.md, "A slow observer").
#
#     tools/slow_observer.sh [STALL_MS]       # after `cargo build --release`
set -uo pipefail
cd "$(dirname "$0")/.."
stall=${1:-5}
out=$(mktemp -d)
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
t0=$(date +%s.%N)
./target/release/teleswarm run --out "$out/none" > "$out/none.log" 2>&1 || { cat "$out/none.log"; exit 1; }
t1=$(date +%s.%N)
python3 docs/examples/decode.py --listen "tcp/127.0.0.1:$port" --seconds 900 --idle 60 \
    --stall-ms "$stall" > "$out/observer.out" 2> "$out/observer.err" &
observer=$!
until grep -q ready "$out/observer.out" 2>/dev/null; do sleep 0.1; done
t2=$(date +%s.%N)
./target/release/teleswarm run --observer "tcp/127.0.0.1:$port" --out "$out/observed" > "$out/observed.log" 2>&1 \
    || { cat "$out/observed.log"; exit 1; }
t3=$(date +%s.%N)
wait "$observer"
echo "no observer: $(echo "$t1 - $t0" | bc) s; observer stalling $stall ms per sample: $(echo "$t3 - $t2" | bc) s"
grep -h trace_sha256 "$out/none/summary.json" "$out/observed/summary.json"
python3 -c "import json, sys; r = json.loads(open(sys.argv[1]).read().splitlines()[1]); \
print('observer heard', r['counts'], 'ended by', r['ended_by'])" "$out/observer.out"
echo "run directories in $out"
