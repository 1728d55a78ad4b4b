#!/usr/bin/env bash
# The whole ROS 2 chain on loopback, as three processes: tb3-sim (a simulated TurtleBot3
# that is also the robot's Zenoh router), the agent with `--driver ros2`, and the planner as
# the fleet's router. Prints the scan-to-cmd_vel latency tb3-sim saw (scan published on the
# robot router -> agent -> fleet router -> planner -> back -> cmd_vel received) and the
# agent's CPU and memory at the LiDAR's rate (5 Hz in the paper world), read from /proc.
# The robot is sent back and forth between its start and its goal every 15 s, so that it
# keeps driving and every scan's answer is a new command.
#
#   tests/benches/ros2-chain.sh [rmw-zenoh|bridge] [jazzy|humble] [SECONDS]
#
# WORLD (default proto/fleet-sim/worlds/paper.toml, robot tb3_0 starting at the origin), BIN
# (default target/release), ROBOT_PORT and FLEET_PORT (27447, 27448) change the setup.
# Build first: cargo build --release -p planner-server -p robot-agent
set -euo pipefail
cd "$(dirname "$0")/../.."
transport=${1:-rmw-zenoh}
distro=${2:-jazzy}
seconds=${3:-60}
bin=${BIN:-target/release}
robot_port=${ROBOT_PORT:-27447}
fleet_port=${FLEET_PORT:-27448}
world=${WORLD:-proto/fleet-sim/worlds/paper.toml}
out=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$out"' EXIT

"$bin/planner-server" serve -m router -l "tcp/127.0.0.1:$fleet_port" \
    --no-multicast-scouting >"$out/planner.log" 2>&1 &
planner=$!
"$bin/robot-agent" tb3-sim --world "$world" --robot tb3_0 \
    --ros-listen "tcp/127.0.0.1:$robot_port" --ros-transport "$transport" \
    --ros-distro "$distro" >"$out/tb3.log" 2>&1 &
tb3=$!
sleep 1
# The robot starts at the world's origin with heading 0, so its odometry frame is the
# world's: --initial-pose 0,0,0 (the default, given here to show where it goes).
"$bin/robot-agent" run --driver ros2 --robot tb3_0 --world "$world" --initial-pose 0,0,0 \
    --ros-connect "tcp/127.0.0.1:$robot_port" --ros-transport "$transport" \
    --ros-distro "$distro" -m client -e "tcp/127.0.0.1:$fleet_port" \
    --no-multicast-scouting >"$out/agent.log" 2>&1 &
agent=$!

. tests/benches/chain-lib.sh
measure_while_driving "$agent" "$seconds"
kill -INT "$agent"; wait "$agent" || true
kill -INT "$tb3"; wait "$tb3" || true
kill -INT "$planner"; wait "$planner" || true

echo "== $transport / $distro, ${seconds} s measured after a 3 s warm-up"
grep -h "tb3_0" "$out/tb3.log" "$out/agent.log" | grep -v "^\s*$" | sed 's/\x1b\[[0-9;]*m//g' \
    | grep -E "scans|cmd_vel|ROS 2" || true
cat "$out/figures.txt"
