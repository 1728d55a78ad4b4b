#!/usr/bin/env bash
# The Pi in CI: cross-build the agent for the TurtleBot3's Raspberry Pi (aarch64, the `pi`
# profile), then run that binary under qemu-user against the host's planner on loopback and
# check that the robot reaches its goal.
#
#   deploy/pi/cross-test.sh          (from any directory; .ci/run calls it)
#
# What it does:
#  1. installs what is missing, and only that: the rustup target aarch64-unknown-linux-gnu,
#     the cross linker and C library (gcc-aarch64-linux-gnu, libc6-dev-arm64-cross), qemu-user,
#     python3 (apt-get, as root or through sudo);
#  2. cargo build --profile pi -p robot-agent --no-default-features (no emulator) --target
#     aarch64-unknown-linux-gnu (linker from
#     .cargo/config.toml) and cargo build --release -p planner-server -p robot-agent, --locked;
#  3. starts `planner-server serve` as the router on a loopback port, runs the aarch64
#     `robot-agent run --driver sim` on the built-in `paper` world under
#     `qemu-aarch64 -L /usr/aarch64-linux-gnu` as its client, polls `planner-server status
#     --json` until tb3_0 is at its goal (TIMEOUT_S, default 120 s: qemu is slow), then
#     SIGTERMs the agent (it stops the robot and prints its summary) and the planner. The
#     agent records its run (`--record`): its summary must count messages and drop none.
# It fails, naming what failed, if a build fails, the planner does not come up, the goal is not
# reached in time, the agent exits non-zero (or not within 20 s of SIGTERM), or its summary
# reports 0 commands applied. It prints the binary's size next to the x86 release build's and
# the timings. Binaries are found through `cargo metadata`, so CARGO_TARGET_DIR is honoured.
set -euo pipefail
cd "$(dirname "$0")/../.."

target=aarch64-unknown-linux-gnu
sysroot=/usr/aarch64-linux-gnu
world=paper
robot=tb3_0
timeout_s=${TIMEOUT_S:-120}
export CARGO_TERM_COLOR=${CARGO_TERM_COLOR:-never}

fail() { echo "cross-test: FAIL: $*" >&2; exit 1; }
now() { date +%s.%N; }
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }
mib() { awk -v n="$1" 'BEGIN { printf "%.1f MiB (%d bytes)", n / 1048576, n }'; }

# ---- 1. what the cross build and the run need, installed only when missing
apt_updated=
apt_install() {
    local sudo=
    if [ "$(id -u)" -ne 0 ]; then
        command -v sudo >/dev/null || fail "need root or sudo to apt-get install $*"
        sudo=sudo
    fi
    command -v apt-get >/dev/null || fail "$* missing and no apt-get here: install them by hand"
    if [ -z "$apt_updated" ]; then
        $sudo apt-get update -qq || fail "apt-get update"
        apt_updated=1
    fi
    echo "cross-test: installing $*"
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null \
        || fail "apt-get install $*"
}
if ! rustup target list --installed 2>/dev/null | grep -qx "$target"; then
    command -v rustup >/dev/null || fail "rustup missing: cannot add the $target target"
    echo "cross-test: rustup target add $target"
    rustup target add "$target" || fail "rustup target add $target"
fi
missing=()
command -v aarch64-linux-gnu-gcc >/dev/null || missing+=(gcc-aarch64-linux-gnu)
[ -e "$sysroot/lib/crt1.o" ] && [ -e "$sysroot/lib/libc.so.6" ] \
    || missing+=(libc6-dev-arm64-cross)
command -v qemu-aarch64 >/dev/null || missing+=(qemu-user)
command -v python3 >/dev/null || missing+=(python3)
if [ ${#missing[@]} -gt 0 ]; then apt_install "${missing[@]}"; fi
command -v qemu-aarch64 >/dev/null || fail "qemu-aarch64 still missing after installing qemu-user"

target_dir=$(cargo metadata --format-version 1 --no-deps --locked \
    | python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])') \
    || fail "cargo metadata (where is the target directory?)"
pi_bin=$target_dir/$target/pi/robot-agent
planner=$target_dir/release/planner-server
x86_agent=$target_dir/release/robot-agent

# ---- 2. builds
t=$(now)
cargo build --profile pi -p robot-agent --no-default-features --target "$target" --bin robot-agent --locked \
    || fail "cross-build of robot-agent for $target (profile pi)"
pi_build_s=$(secs "$t" "$(now)")
t=$(now)
# The host's agent only for the size comparison; built with the planner, they share their
# dependencies' builds.
cargo build --release -p planner-server -p robot-agent --locked \
    || fail "host build of planner-server and robot-agent"
host_build_s=$(secs "$t" "$(now)")
file_out=$(file -b "$pi_bin" 2>/dev/null || true)
case "$file_out" in
    ''|*aarch64*|*ARM\ aarch64*) ;;
    *) fail "$pi_bin is not an aarch64 binary: $file_out" ;;
esac

# ---- 3. loopback: the host's planner, the Pi's agent under qemu
out=$(mktemp -d)
planner_pid=
agent_pid=
stop() { # pid: SIGTERM, up to 10 s, then SIGKILL
    local pid=$1 i
    [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null || return 0
    kill -TERM "$pid" 2>/dev/null || true
    for i in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
}
cleanup() {
    stop "$agent_pid"
    stop "$planner_pid"
    rm -rf "$out"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
show_logs() {
    local f
    for f in "$out"/planner.log "$out"/agent.log; do
        [ -s "$f" ] && { echo "---- last lines of $(basename "$f")"; tail -n 20 "$f"; }
    done >&2
}

id="pi-ci-$$"   # our planner's id: a status answer from any other planner is not ours
zflags=(-m client --no-multicast-scouting)
# "yes" when our planner reports the robot at its goal, "no" when it knows the robot but it
# is not there yet, "absent" when the robot (or our planner) is not in the answer.
at_goal() {
    "$planner" status --json --timeout 1 "${zflags[@]}" -e "tcp/127.0.0.1:$port" \
        2>/dev/null | python3 -c '
import json, sys
planner, robot = sys.argv[1], sys.argv[2]
try:
    answers = json.load(sys.stdin)
except ValueError:
    answers = []
state = "absent"
for a in answers:
    if a.get("planner") != planner:
        continue
    for r in a.get("robots", []):
        if r.get("robot") == robot:
            state = "yes" if r.get("at_goal") is True else "no"
print(state)' "$id" "$robot"
}

# The port: picking a free one first (bind port 0 in python3, close, hand it on) races with
# anything else that binds meanwhile. Instead the planner itself binds a port drawn from
# 20000-51999; if it cannot (it exits at once when the port is taken), draw another, up to
# five times. It is up when it answers `status` on that port with our id.
port=
for attempt in 1 2 3 4 5; do
    try=$(( 20000 + (RANDOM * 32768 + RANDOM + $$) % 32000 ))
    "$planner" serve --id "$id" -m router -l "tcp/127.0.0.1:$try" --no-multicast-scouting \
        >"$out/planner.log" 2>&1 &
    planner_pid=$!
    up=
    up_by=$(( $(date +%s) + 30 ))
    while [ "$(date +%s)" -lt "$up_by" ]; do
        kill -0 "$planner_pid" 2>/dev/null || break
        port=$try
        if "$planner" status --json --timeout 1 "${zflags[@]}" -e "tcp/127.0.0.1:$port" \
            2>/dev/null | grep -q "\"planner\": \"$id\""; then
            up=1
            break
        fi
        sleep 0.3
    done
    [ -n "$up" ] && break
    if kill -0 "$planner_pid" 2>/dev/null; then
        show_logs
        fail "planner-server serve on tcp/127.0.0.1:$try is running but does not answer status within 30 s"
    fi
    wait "$planner_pid" 2>/dev/null || true
    planner_pid=
    port=
    echo "cross-test: planner could not listen on port $try (attempt $attempt), trying another"
done
[ -n "$port" ] || { show_logs; fail "planner-server serve could not listen on any of 5 loopback ports"; }
echo "cross-test: planner $id listening on tcp/127.0.0.1:$port"

t_run=$(now)
qemu-aarch64 -L "$sysroot" "$pi_bin" run --driver sim --world "$world" --robot "$robot" --json \
    --record "$out/agent.mcap" \
    "${zflags[@]}" -e "tcp/127.0.0.1:$port" >"$out/agent.json" 2>"$out/agent.log" &
agent_pid=$!
reached=
state=absent
deadline=$(( $(date +%s) + timeout_s ))
while [ "$(date +%s)" -lt "$deadline" ]; do
    if ! kill -0 "$agent_pid" 2>/dev/null; then
        rc=0; wait "$agent_pid" || rc=$?
        agent_pid=
        show_logs
        fail "the aarch64 robot-agent exited by itself (status $rc) before $robot reached its goal"
    fi
    kill -0 "$planner_pid" 2>/dev/null || { show_logs; fail "planner-server died during the run"; }
    state=$(at_goal || true)
    if [ "$state" = yes ]; then reached=1; break; fi
    sleep 0.5
done
run_s=$(secs "$t_run" "$(now)")
if [ -z "$reached" ]; then
    show_logs
    if [ "$state" = absent ]; then
        fail "$robot never showed up in the planner's status within ${timeout_s} s (agent under qemu did not join?)"
    fi
    fail "$robot did not reach its goal within ${timeout_s} s (last status: at_goal $state)"
fi

# Stop the agent the way systemd does; it stops the robot and prints its summary.
kill -TERM "$agent_pid"
rc=
for i in $(seq 1 200); do # up to 20 s
    if ! kill -0 "$agent_pid" 2>/dev/null; then rc=0; wait "$agent_pid" || rc=$?; break; fi
    sleep 0.1
done
if [ -z "$rc" ]; then
    show_logs
    fail "the aarch64 robot-agent did not exit within 20 s of SIGTERM"
fi
agent_pid=
[ "$rc" -eq 0 ] || { show_logs; fail "the aarch64 robot-agent exited with status $rc after SIGTERM"; }
# The agent's exit summary, as `run --json` prints it: commands applied.
applied=$(python3 -c 'import json, sys; print(json.load(sys.stdin)["gate"]["applied"])' \
    <"$out/agent.json" 2>/dev/null || true)
[ -n "$applied" ] || { show_logs; fail "the agent printed no JSON summary"; }
[ "$applied" -gt 0 ] || { show_logs; fail "the agent's summary reports 0 commands applied"; }
# Its own recording (`--record`: mcap with zstd, cross-compiled C): finished on SIGTERM,
# messages written, none dropped.
recorded=$(python3 -c 'import json, sys; r = json.load(sys.stdin)["recording"]; print(r["messages"], r["dropped"])' \
    <"$out/agent.json" 2>/dev/null || true)
read -r rec_messages rec_dropped <<<"$recorded"
[ -n "$rec_messages" ] || { show_logs; fail "the agent's summary has no recording (--record)"; }
[ "$rec_messages" -gt 0 ] && [ "$rec_dropped" -eq 0 ] \
    || { show_logs; fail "the agent's recording: $rec_messages messages, $rec_dropped dropped"; }
[ -s "$out/agent.mcap" ] || { show_logs; fail "the agent's recording $out/agent.mcap is missing or empty"; }

stop "$planner_pid"
planner_rc=0; wait "$planner_pid" 2>/dev/null || planner_rc=$?
planner_pid=
[ "$planner_rc" -eq 0 ] || echo "cross-test: note: planner-server exited with status $planner_rc on SIGTERM"

echo "== the agent's summary (aarch64 under qemu)"
cat "$out/agent.json"
echo "== sizes"
echo "robot-agent aarch64, profile pi:  $(mib "$(stat -c %s "$pi_bin")")  $pi_bin"
echo "robot-agent x86_64, release:      $(mib "$(stat -c %s "$x86_agent")")  $x86_agent"
echo "== timings"
echo "cross-build (profile pi): ${pi_build_s} s; host planner build: ${host_build_s} s"
echo "agent start under qemu to $robot at its goal: ${run_s} s (limit ${timeout_s} s)"
echo "cross-test: OK: the aarch64 agent drove $robot to its goal against the host planner ($applied commands applied)"
