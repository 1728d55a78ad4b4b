# Shared by ros2-chain.sh and tb3-chain.sh (sourced, not run): drive the robot back and forth
# between its start and the world's goal through the planner, and read the agent's CPU and
# memory from /proc meanwhile. Needs $bin, $fleet_port and $world set.

# CPU ticks (user + system) of a process; USER_HZ is 100 on Linux.
ticks() { awk '{ sub(/.*\) /, ""); print $12 + $13 }' "/proc/$1/stat"; }

goal() {
    "$bin/planner-server" goal tb3_0 "$1" "$2" -m client -e "tcp/127.0.0.1:$fleet_port" \
        --no-multicast-scouting >/dev/null 2>&1 || echo "goal $1,$2 not confirmed" >&2
}

# measure_while_driving AGENT_PID SECONDS: after a 3 s warm-up, sends the robot to the world's
# goal for tb3_0 and back to the origin every 15 s for SECONDS; then prints the agent's CPU
# share and RSS over that time.
measure_while_driving() {
    local agent=$1 seconds=$2 gx gy t0 t1 s0 s1 rss hwm end leg=0 left
    read -r gx gy < <(awk '/^\[\[robots\]\]/ { r = 1 } r && /^goal/ {
        gsub(/[\[\],]/, " "); print $3, $4; exit }' "$world")
    sleep 3
    t0=$(ticks "$agent"); s0=$(date +%s.%N)
    end=$(( $(date +%s) + seconds ))
    while [ "$(date +%s)" -lt "$end" ]; do
        if [ $((leg % 2)) -eq 0 ]; then goal "$gx" "$gy"; else goal 0 0; fi
        leg=$((leg + 1))
        left=$(( end - $(date +%s) ))
        sleep $(( left < 15 ? (left > 0 ? left : 0) : 15 ))
    done
    t1=$(ticks "$agent"); s1=$(date +%s.%N)
    rss=$(awk '/^VmRSS/ { print $2 }' "/proc/$agent/status")
    hwm=$(awk '/^VmHWM/ { print $2 }' "/proc/$agent/status")
    awk -v t0="$t0" -v t1="$t1" -v s0="$s0" -v s1="$s1" -v rss="$rss" -v hwm="$hwm" 'BEGIN {
        printf "agent: %.2f%% of one core, RSS %.1f MiB (peak %.1f MiB)\n",
            100 * (t1 - t0) / 100 / (s1 - s0), rss / 1024, hwm / 1024 }' >"$out/figures.txt"
}
