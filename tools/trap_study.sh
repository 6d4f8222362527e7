#!/bin/sh
# The flux-against-potential trap study (docs/experiments.md, "Flux against potential: a trap
# study"): for every geometry of config/scenarios/traps/, one sweep of the potential field over
# eta x rho_0 and one of the flux field over the obstacle's flux W, then the tables.
#
#   tools/trap_study.sh [OUT] [SEEDS] [JOBS]      # defaults: runs/traps 3 1
#
# OUT must not hold an earlier study (every sweep refuses a directory that is not empty).
set -eu
out=${1:-runs/traps}
seeds=${2:-3}
jobs=${3:-1}
bin=${TELESWARM:-target/release/teleswarm}
family="corner-60 corner-90 corner-120 gap-1p5 gap-3p0 gap-5p0 u-trap passage-3p0"
for g in $family; do
    f=config/scenarios/traps/$g.toml
    "$bin" sweep "$f" --set obstacles.field=potential \
        --set obstacles.potential_field.eta=0.5,1,2,4 --set obstacles.potential_field.influence_m=1,2,3 \
        --seeds "$seeds" --jobs "$jobs" --out "$out/$g-potential"
    "$bin" sweep "$f" --set obstacles.field=flux --set 'obstacles.list[0].flux=3,6,12,24' \
        --seeds "$seeds" --jobs "$jobs" --out "$out/$g-flux"
done
python3 tools/trap_table.py $(for g in $family; do echo "$out/$g-potential $out/$g-flux"; done)
