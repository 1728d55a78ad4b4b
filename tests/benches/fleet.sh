#!/usr/bin/env bash
# A fleet at scale on one machine (issue 17): the planner as the fleet's router and
# `fleet-swarm` with ROBOTS virtual robots at 10 Hz, each robot replaying the paper's scan,
# the robots 10 m apart with their goals 3 m ahead. With two cores or more, the planner is
# pinned to core 0 and the generator to core 1 (`taskset`); --unpinned leaves them to the
# scheduler. Prints the swarm's report: latency, misses, duplicates, gaps, both processes'
# CPU and memory over the window (from /proc), and the planner's shed scans and plan step.
#
#   tests/benches/fleet.sh [--unpinned] ROBOTS [SECONDS] [more fleet-swarm flags]
#
# e.g. `tests/benches/fleet.sh 1000 10`, or `tests/benches/fleet.sh 200 10 --goal-ahead 100`.
# BIN (default target/release) and FLEET_PORT (27460) change the setup; PLANNER_FLAGS are
# added to the planner's command line; PLANNER runs another program in the planner's place,
# given `serve` and the same flags (a relative path is from the repository's root), e.g.
# target/release/examples/zenoh_floor, the floor under the planner's CPU per scan.
# Build first: cargo build --release -p planner-server -p fleet-swarm (and for the floor
# cargo build --release -p fleet-swarm --example zenoh_floor)
set -euo pipefail
cd "$(dirname "$0")/../.."
pin=yes
if [ "${1:-}" = --unpinned ]; then
    pin=no
    shift
fi
robots=${1:?usage: tests/benches/fleet.sh [--unpinned] ROBOTS [SECONDS] [fleet-swarm flags]}
seconds=${2:-10}
shift $(($# < 2 ? $# : 2))
bin=${BIN:-target/release}
fleet_port=${FLEET_PORT:-27460}
planner_bin=${PLANNER:-$bin/planner-server}
for b in "$planner_bin" "$bin/fleet-swarm"; do
    [ -x "$b" ] || {
        echo "$b is missing: cargo build --release -p planner-server -p fleet-swarm" \
            "(and --example zenoh_floor for the floor)" >&2
        exit 1
    }
done
if [ "$pin" = yes ] && [ "$(nproc)" -lt 2 ]; then
    echo "one core only: running unpinned" >&2
    pin=no
fi
core0=() core1=()
[ "$pin" = yes ] && core0=(taskset -c 0) core1=(taskset -c 1)
out=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$out"' EXIT

# The swarm's robots never move: the planner's progress watch would back them off after 10 s
# and stop them as `stuck` after 45 s, skipping their QP, and the figures would change
# halfway. The planner here never gives up (unless PLANNER_FLAGS names other settings).
cat >"$out/planner.toml" <<'TOML'
[safety.progress]
stall_s = 1e9
give_up_s = 1e9
TOML
settings=(--settings "$out/planner.toml")
[[ " ${PLANNER_FLAGS:-} " == *" --settings "* ]] && settings=()
[ -n "${PLANNER:-}" ] && settings=()
# shellcheck disable=SC2086 # PLANNER_FLAGS is a list of flags
"${core0[@]}" "$planner_bin" serve -m router -l "tcp/127.0.0.1:$fleet_port" \
    --no-multicast-scouting "${settings[@]}" ${PLANNER_FLAGS:-} >"$out/planner.log" 2>&1 &
planner=$!
sleep 1
echo "== $robots robots at 10 Hz for $seconds s, pinned: $pin"
"${core1[@]}" "$bin/fleet-swarm" --robots "$robots" --duration "$seconds" -m client \
    -e "tcp/127.0.0.1:$fleet_port" --no-multicast-scouting --planner-pid "$planner" "$@"
kill -INT "$planner"
wait "$planner" || true
