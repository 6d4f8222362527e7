#!/usr/bin/env bash
# The empirical delay margin (issue 11 item 7): the default scenario in process with the UAV-UAV
# delays drawn uniform on [0, MAX] s, redrawn every 10 ms as in the default (PROCESS=uniform), or
# held at MAX s (PROCESS=constant), for each MAX, each with the delay bound chosen below and the
# timeouts validation then requires (the negotiation's member, vote, switch and silent-link ones,
# and the failsafe's neighbour timeout), for SEEDS seeds. One line per run: the process, MAX, the
# bound, the seed, the final-hover formation rms error, when it gathered, whether it passed.
# Usage: tools/delay_margin.sh OUT_DIR SEEDS MAX...   (TELESWARM: the binary, default target/release)
set -euo pipefail
out=$1; seeds=$2; shift 2
exe=${TELESWARM:-target/release/teleswarm}
process=${PROCESS:-uniform}
mkdir -p "$out"
printf 'process\tmax_s\tbound_s\tseed\tfinal_rms_m\tgathered_at_s\tpassed\n'
for max in "$@"; do
  # The default's bound is 1.2 s for draws up to 0.8 s; beyond that, the draw's maximum plus 0.4 s.
  read -r bound member vote switch silent neighbour < <(python3 -c "
m=$max; b=max(1.2, m+0.4); member=max(2.5, 1+b+0.3); vote=max(2.5, 2*b+0.1); sw=max(3.8, vote+b+0.1)
silent=max(1.5, b+0.3)
print(round(b,3), round(member,3), round(vote,3), round(sw,3), round(silent,3), round(silent,3))")
  for seed in $(seq 1 "$seeds"); do
    dir="$out/$process-$max-seed$seed"
    delay="{ process = \"uniform\", min_s = 0.0, max_s = $max, hold_s = 0.01 }"
    [ "$process" = constant ] && delay="{ process = \"constant\", value_s = $max }"
    "$exe" run --transport inproc --no-views --seed "$seed" --out "$dir" \
      --set "network.uav_to_uav.delay=$delay" \
      --set network.uav_to_uav.delay_bound_s="$bound" --set negotiation.member_timeout_s="$member" \
      --set negotiation.vote_timeout_s="$vote" --set negotiation.switch_delay_s="$switch" \
      --set negotiation.silent_link_timeout_s="$silent" --set failsafe.neighbour_timeout_s="$neighbour" >/dev/null 2>"$dir.err" ||
      { printf '%s\t%s\t%s\t%s\tfailed: %s\n' "$process" "$max" "$bound" "$seed" "$(grep -m1 error "$dir.err")"; continue; }
    jq -r --arg p "$process" --arg m "$max" --arg b "$bound" --arg s "$seed" \
      '[$p, $m, $b, $s, .formation_rms_error_m, (.formation_gathered_at_s // "never"), .passed_obstacles] | @tsv' "$dir/summary.json"
  done
done
