#!/bin/bash
# Two hosts on one machine, and what crossing between them costs.
#
#   cargo build --release -p skyisles -p skyisles-bridge --example ping
#   sudo deploy/hosts/measure.sh [SKYISLES] [REPETITIONS]
#
# Makes two network namespaces joined by a veth pair (10.78.0.1 and 10.78.0.2) and runs
# each process in a mount namespace of its own with a private /dev/shm and temporary
# folder, so each "host" has its own iceoryx2 shared memory and only zenoh joins them
# (what tests/integration/hosts.rs does). Then, for each case, the same two-island run
# on one host (both islands in the first namespace) and on two (island 1 joined from
# the second), REPETITIONS times each, alternating, and prints the time per generation
# of island 0 while both run: the span between the first and the last batch it
# received, from its migrations.csv, divided by the generations between them (start-up
# and the join are not in it). First, the zenoh leg alone: round trips of a sealed
# migrant-sized sample between the namespaces (the `ping` example beside SKYISLES).
# Needs root, ip, unshare and python3.
set -euo pipefail
BIN=$(realpath "${1:-target/release/skyisles}")
REPS=${2:-3}
T=skm$$
# Short: iceoryx2 keeps Unix sockets under TMPDIR, and their paths must fit 108 bytes.
WORK=$(mktemp -d /tmp/skh.XXXXXX)
teardown() {
  for h in a b; do
    for p in $(ip netns pids "$T$h" 2>/dev/null); do kill -9 "$p" 2>/dev/null || true; done
    ip netns del "$T$h" 2>/dev/null || true
  done
  [ -n "${KEEP:-}" ] || rm -rf "$WORK"
}
trap teardown EXIT
ip netns add "${T}a"; ip netns add "${T}b"
ip link add "${T}va" type veth peer name "${T}vb"
ip link set "${T}va" netns "${T}a"; ip link set "${T}vb" netns "${T}b"
ip -n "${T}a" addr add 10.78.0.1/24 dev "${T}va"; ip -n "${T}b" addr add 10.78.0.2/24 dev "${T}vb"
for h in a b; do ip -n "$T$h" link set "$T"v$h up; ip -n "$T$h" link set lo up; done

# on HOST ARGS…: skyisles ARGS… on host a or b.
on() {
  local host=$1; shift
  mkdir -p "$WORK/tmp-$host"
  ip netns exec "$T$host" unshare -m --propagation private \
    sh -c 'mount -t tmpfs tmpfs /dev/shm && exec "$0" "$@"' env TMPDIR="$WORK/tmp-$host" "$BIN" "$@"
}

# µs per generation of island 0, from its received batches.
per_generation() {
  python3 - "$1/migrations.csv" <<'PY'
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["to"] == "0"]
t = [float(r["time_s"]) for r in rows]; g = [int(r["generation"]) for r in rows]
print(f"{1e6 * (max(t) - min(t)) / (max(g) - min(g)):.1f}")
PY
}

one_host() { # OUT ARGS…
  local out=$1; shift
  on a run "$@" --quiet --no-polish --out "$out" > /dev/null
  per_generation "$out"
}

two_hosts() { # OUT ARGS…
  local out=$1; shift
  on a run "$@" --quiet --no-polish --out "$out" --remote-islands 1 --listen tcp/10.78.0.1:7447 \
    > /dev/null 2> "$out.err" &
  local coordinator=$!
  # The coordinator writes the run's token into its plan folder (never onto a command line).
  for _ in $(seq 300); do
    [ -s "$out/islands/join-token" ] && break
    sleep 0.05
  done
  on b join tcp/10.78.0.1:7447 --token-file "$out/islands/join-token" --out "$out-join" 2> "$out-join.err"
  wait "$coordinator"
  per_generation "$out"
}

PING="$(dirname "$BIN")/examples/ping"
if [ -x "$PING" ]; then
  ip netns exec "${T}a" "$PING" serve tcp/10.78.0.1:7448 > /dev/null 2>&1 &
  sleep 0.5
  ip netns exec "${T}b" "$PING" tcp/10.78.0.1:7448 3000
else
  echo "($PING not built: no round-trip measurement)"
fi

printf '%-58s %12s %12s %8s\n' "case (2 islands, µs per generation)" "one host" "two hosts" "ratio"
while IFS='|' read -r name args; do
  best1=""; best2=""
  for r in $(seq "$REPS"); do
    # shellcheck disable=SC2086
    a=$(one_host "$WORK/one-$r" $args); b=$(two_hosts "$WORK/two-$r" $args)
    best1=$(python3 -c "print(min(x for x in [$a, ${best1:-$a}]))")
    best2=$(python3 -c "print(min(x for x in [$b, ${best2:-$b}]))")
    rm -rf "$WORK"/one-* "$WORK"/two-*
  done
  printf '%-58s %12s %12s %8s\n' "$name" "$best1" "$best2" "$(python3 -c "print(f'{$best2 / $best1:.3f}')")"
done <<'CASES'
--sync, the default GA, a batch every 10 generations|--islands ga:1,ga:1 --max-generations 6000 --stagnation 0 --sync --seed 1
asynchronous, the default GA, a batch every 10 generations|--islands ga:1,ga:1 --max-generations 6000 --stagnation 0 --seed 1
CASES
