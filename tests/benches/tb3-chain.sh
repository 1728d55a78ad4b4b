#!/usr/bin/env bash
# A bare TurtleBot3 on loopback, as three processes: `robot-agent tb3-emulate` (the OpenCR
# board and the LiDAR on two pseudo-terminals, played from the simulator), the agent with
# `--driver tb3` on them, and the planner as the fleet's router. Prints the agent's summary
# (the serial links' counters) and its CPU and memory, read from /proc, while it drives: the
# robot is sent back and forth between its start and its goal every 15 s.
#
#   tests/benches/tb3-chain.sh [lds01|lds02|lds03] [SECONDS]
#
# WORLD (default proto/fleet-sim/worlds/paper.toml, robot tb3_0 starting at the origin), BIN
# (default target/release) and FLEET_PORT (27458) change the setup.
# Build first: cargo build --release -p planner-server -p robot-agent
set -euo pipefail
cd "$(dirname "$0")/../.."
model=${1:-lds01}
seconds=${2:-60}
bin=${BIN:-target/release}
fleet_port=${FLEET_PORT:-27458}
world=${WORLD:-proto/fleet-sim/worlds/paper.toml}
out=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$out"' EXIT

"$bin/planner-server" serve -m router -l "tcp/127.0.0.1:$fleet_port" \
    --no-multicast-scouting >"$out/planner.log" 2>&1 &
planner=$!
"$bin/robot-agent" tb3-emulate --world "$world" --robot tb3_0 --lidar-model "$model" \
    --link-dir "$out/dev" --calibration-ms 500 >"$out/emulator.log" 2>&1 &
emulator=$!
for _ in $(seq 50); do [ -e "$out/dev/lidar" ] && break; sleep 0.1; done
# Half a second of gyro calibration instead of the firmware's 5 s.
printf '[tb3]\ngyro_calibration_s = 0.5\n' >"$out/agent.toml"
"$bin/robot-agent" run --driver tb3 --robot tb3_0 --world "$world" --initial-pose 0,0,0 \
    --opencr "$out/dev/opencr" --lidar "$out/dev/lidar" --lidar-model "$model" \
    --settings "$out/agent.toml" -m client -e "tcp/127.0.0.1:$fleet_port" \
    --no-multicast-scouting >"$out/agent.log" 2>&1 &
agent=$!

. tests/benches/chain-lib.sh
measure_while_driving "$agent" "$seconds"
kill -INT "$agent"; wait "$agent" || true
kill -INT "$emulator"; wait "$emulator" || true
kill -INT "$planner"; wait "$planner" || true

echo "== $model, ${seconds} s measured after a 3 s warm-up"
sed 's/\x1b\[[0-9;]*m//g' "$out/agent.log" "$out/emulator.log" | grep "tb3_0" || true
cat "$out/figures.txt"
