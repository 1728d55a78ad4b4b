#!/usr/bin/env bash
# The whole ROS 2 chain on loopback, as three processes: tb3-sim (a simulated TurtleBot3
# that is also the robot's Zenoh router), the agent with `--driver ros2`, and the planner as
# the fleet's router. Prints the scan-to-cmd_vel latency tb3-sim saw (scan published on the
# robot router -> agent -> fleet router -> planner -> back -> cmd_vel received) and the
# agent's CPU and memory at the LiDAR's rate (5 Hz in the paper world), read from /proc.
# The robot is sent back and forth between its start and its goal every 15 s, so that it
# keeps driving and every scan's answer is a new command.
#
#   deploy/bench/ros2-chain.sh [rmw-zenoh|bridge] [jazzy|humble] [SECONDS]
#
# WORLD (default deploy/worlds/paper.toml, robot tb3_0 starting at the origin), BIN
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
world=${WORLD:-deploy/worlds/paper.toml}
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

# CPU ticks (user + system) of a process; USER_HZ is 100 on Linux.
ticks() { awk '{ sub(/.*\) /, ""); print $12 + $13 }' "/proc/$1/stat"; }
goal() {
    "$bin/planner-server" goal tb3_0 "$1" "$2" -m client -e "tcp/127.0.0.1:$fleet_port" \
        --no-multicast-scouting >/dev/null 2>&1 || echo "goal $1,$2 not confirmed" >&2
}
# The world's goal for tb3_0, and back to the start.
read -r gx gy < <(awk '/^\[\[robots\]\]/ { r = 1 } r && /^goal/ {
    gsub(/[\[\],]/, " "); print $3, $4; exit }' "$world")
sleep 3
t0=$(ticks "$agent"); s0=$(date +%s.%N)
end=$(( $(date +%s) + seconds ))
leg=0
while [ "$(date +%s)" -lt "$end" ]; do
    if [ $((leg % 2)) -eq 0 ]; then goal "$gx" "$gy"; else goal 0 0; fi
    leg=$((leg + 1))
    left=$(( end - $(date +%s) ))
    sleep $(( left < 15 ? (left > 0 ? left : 0) : 15 ))
done
t1=$(ticks "$agent"); s1=$(date +%s.%N)
rss=$(awk '/^VmRSS/ { print $2 }' "/proc/$agent/status")
hwm=$(awk '/^VmHWM/ { print $2 }' "/proc/$agent/status")
kill -INT "$agent"; wait "$agent" || true
kill -INT "$tb3"; wait "$tb3" || true
kill -INT "$planner"; wait "$planner" || true

echo "== $transport / $distro, ${seconds} s measured after a 3 s warm-up"
grep -h "tb3_0" "$out/tb3.log" "$out/agent.log" | grep -v "^\s*$" | sed 's/\x1b\[[0-9;]*m//g' \
    | grep -E "scans|cmd_vel|ROS 2" || true
awk -v t0="$t0" -v t1="$t1" -v s0="$s0" -v s1="$s1" -v rss="$rss" -v hwm="$hwm" 'BEGIN {
    printf "agent: %.2f%% of one core, RSS %.1f MiB (peak %.1f MiB)\n",
        100 * (t1 - t0) / 100 / (s1 - s0), rss / 1024, hwm / 1024 }'
