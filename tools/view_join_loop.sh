#!/usr/bin/env bash
# The known problem of docs/viewing.md: runs of the 30 s default scenario over Zenoh, each with a
# `view --connect` joining at netem's endpoint, and how many of the runs failed.
# Usage: tools/view_join_loop.sh OUT_DIR RUNS [mtls|open]   (TELESWARM: the binary)
# mtls makes credentials with `plan --secure` in OUT_DIR and gives the view the scenario.
set -euo pipefail
out=$1; runs=$2; mode=${3:-mtls}
exe=${TELESWARM:-target/release/teleswarm}
mkdir -p "$out"
scenario="$out/scenario.toml"
cp config/scenarios/paper.toml "$scenario"
view_args=()
if [ "$mode" = mtls ]; then
  "$exe" plan --hosts 1 --secure "$out/credentials" >/dev/null
  printf '\n[security]\nmode = "mtls"\ncredentials = "%s"\n' "$(realpath "$out/credentials")" >> "$scenario"
  view_args=(--scenario "$scenario")
fi
failed=0
for i in $(seq 1 "$runs"); do
  "$exe" run "$scenario" --set duration_s=30 --set metrics.final_hover_s=2 --no-views --out "$out/run$i" \
    > "$out/run$i.out" 2> "$out/run$i.err" &
  run=$!
  ep=""
  for _ in $(seq 1 100); do
    ep=$(grep -o "netem listens on [^,]*" "$out/run$i.err" | awk '{print $4}' || true)
    [ -n "$ep" ] && break
    sleep 0.1
  done
  "$exe" view --connect "$ep" --listen 127.0.0.1:0 "${view_args[@]}" 2> "$out/view$i.err" &
  view=$!
  if wait "$run"; then echo "run $i: ok"; else failed=$((failed + 1)); echo "run $i: failed: $(grep -m1 'left the run' "$out/run$i.err" || grep -m1 error "$out/run$i.err")"; fi
  wait "$view" || true
done
echo "$mode: $failed of $runs runs failed"
