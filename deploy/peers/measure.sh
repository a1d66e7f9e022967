#!/usr/bin/env bash
# The peer table of deploy/peers/README.md: pygmo pso and sga, 6000 generations × 100,
# on the seed preset at 40, 34 and 30 dBW and at T = 40, 80 and 140 s.
# Usage: deploy/peers/measure.sh SEEDS CSV [JOBS [OPTION…]]; SEEDS as 1-3 or 4,5; the
# OPTIONs go to pygmo_peers.py (e.g. --init straight, --fitness penalty; default: the
# seed's fitness and pygmo's uniform initial population). Runs already in CSV are
# skipped, so a second call adds seeds. The binary: $SKYISLES, default
# target/release/skyisles.
set -euo pipefail
seeds=${1:?seeds, e.g. 1-3}
csv=${2:?csv file}
jobs=${3:-2}
shift $(($# < 3 ? $# : 3))
here=$(dirname "$0")
skyisles=${SKYISLES:-target/release/skyisles}
run() {
    nice -n 19 python3 "$here/pygmo_peers.py" --skyisles "$skyisles" --seeds "$seeds" --csv "$csv" --jobs "$jobs" \
        "$@"
}
run "$@" --label "40 dBW, T 20 s"
run "$@" --label "34 dBW, T 20 s" --set 'power.p_wpt_w="34 dBW"'
run "$@" --label "30 dBW, T 20 s" --set 'power.p_wpt_w="30 dBW"'
run "$@" --label "40 dBW, T 40 s" --set time.flight_s=40
run "$@" --label "40 dBW, T 80 s" --set time.flight_s=80
run "$@" --label "40 dBW, T 140 s" --set time.flight_s=140
