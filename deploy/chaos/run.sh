#!/usr/bin/env bash
# The fleet chaos run of issue 31, for as long as you like (default 10 minutes): twelve
# simulated robots patrolling on the real agent loop in real time, two planner processes, a
# router, and a fault every 6 s (planner SIGKILL and SIGSTOP, router restart, a robot's link
# down 1 s and 5 s, a LiDAR blank, an odometry jump, garbage on a robot's keys). As root,
# each planner and each robot's link is in a network namespace of its own (link-local veth
# pairs to the router, deleted at the end) and a link goes down with `ip link set down`;
# otherwise everything is on loopback. It stops by itself and prints the report per fault
# kind (BENCHMARKS.md keeps one).
#
#   deploy/chaos/run.sh [MINUTES] [SEED]        FLEET_CHAOS_NETNS=auto|require|off
#
# Release builds, so that the planners and robots run at the speed they would on a real
# fleet; CI runs the same test for two minutes in its debug build (`cargo test --workspace`).
set -euo pipefail
cd "$(dirname "$0")/../.."
minutes="${1:-10}"
seed="${2:-20261225}"
if ! [[ $minutes =~ ^[0-9]+$ ]] || (( minutes < 1 )); then
    echo "usage: $0 [MINUTES] [SEED]  (MINUTES: a whole number, at least 1)" >&2
    exit 2
fi
cargo build --release --locked -p planner-server
FLEET_CHAOS_SECONDS=$((minutes * 60)) FLEET_CHAOS_SEED="$seed" \
    cargo test --release --locked -p system-tests --test chaos -- --nocapture
