#!/usr/bin/env bash
# The DCM and the robot as two processes on loopback, as a user runs them (docs/testbed.md):
# musel serve on an ephemeral port, musel robot connecting to it; then the DCM killed under
# a robot running in real time. Every wait is bounded; the script cleans up after itself.
# Usage: serve_and_robot.sh MUSEL SOURCE_DIR SCRATCH
set -euo pipefail
musel=$1
src=$2
scratch=$3
rm -rf "$scratch"
mkdir -p "$scratch"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
# Waits (at most $2 tenths of a second) for process $1 to end.
await_exit() {
  for _ in $(seq "$2"); do
    kill -0 "$1" 2>/dev/null || return 0
    sleep 0.1
  done
  return 1
}

# Starts musel serve in the background; sets port and server_pid.
start_server() {
  local out=$1
  shift
  timeout 120 "$musel" serve --model "$src/examples/robot/plant.yaml" --port 0 "$@" \
    >"$out" 2>"$out.err" &
  server_pid=$!
  pids+=("$server_pid")
  port=""
  for _ in $(seq 100); do
    port=$(sed -n 's/^musel serve: listening on 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$out")
    [[ -n "$port" ]] && return 0
    sleep 0.1
  done
  fail "musel serve did not say where it listens: $(cat "$out" "$out.err")"
}

# 1. Five missions of the open plant through TCP; the trace is the identification format.
start_server "$scratch/serve1.out" --decide uniform --sessions 1
timeout 60 "$musel" robot --scenario "$src/examples/robot/arena.yaml" --connect "127.0.0.1:$port" \
  --missions 5 --seed 3 --trace "$scratch/trace.txt" --snapshot "$scratch/arena.png" \
  --json >"$scratch/robot1.json" 2>"$scratch/robot1.err" || fail "robot exited with $?: $(cat "$scratch/robot1.err")"
await_exit "$server_pid" 100 || fail "serve did not stop after its one session"
grep -q '"returned"' "$scratch/robot1.json" || fail "no JSON summary"
[[ $(grep -vc '^#' "$scratch/trace.txt") == 5 ]] || fail "trace has not 5 missions"
[[ ! -e "$scratch/trace.txt.partial" ]] || fail "partial trace left behind"
head -c 4 "$scratch/arena.png" | grep -q PNG || fail "snapshot is not a PNG"
grep -q "session 1 closed" "$scratch/serve1.out.err" || fail "serve did not log the session"
# The trace feeds the identification as it is.
"$musel" identify "$src/examples/robot/plant.yaml" "$scratch/trace.txt" -o "$scratch/costs.csv" \
  >/dev/null || fail "identify refused the robot's trace"

# 2. The same seed again, under a second server: the same trace (determinism across processes).
start_server "$scratch/serve2.out" --decide uniform --sessions 1
timeout 60 "$musel" robot --scenario "$src/examples/robot/arena.yaml" --connect "127.0.0.1:$port" \
  --missions 5 --seed 3 --trace "$scratch/trace2.txt" --quiet || fail "second robot run failed"
await_exit "$server_pid" 100 || fail "the second serve did not stop after its one session"
diff <(grep -v '^#' "$scratch/trace.txt") <(grep -v '^#' "$scratch/trace2.txt") >/dev/null ||
  fail "the same seed gave a different trace"

# 3. The DCM goes away under a robot running in real time: motors stop, the trace so far is
# kept, exit code 3 (after the reconnect attempts fail).
start_server "$scratch/serve3.out" --decide uniform
(
  code=0
  timeout 120 "$musel" robot --scenario "$src/examples/robot/arena.yaml" \
    --connect "127.0.0.1:$port" --missions 3 --realtime --reconnect 2 \
    --trace "$scratch/trace3.txt" >"$scratch/robot3.out" 2>"$scratch/robot3.err" || code=$?
  echo "$code" >"$scratch/robot3.code"
) &
robot_pid=$!
pids+=("$robot_pid")
sleep 1.5
kill "$server_pid"
# Within a second of mission time (real time here) plus two reconnect attempts.
await_exit "$robot_pid" 200 || fail "the robot did not stop after the DCM went away"
code=$(cat "$scratch/robot3.code")
[[ $code == 3 ]] || fail "robot exit code $code, expected 3: $(cat "$scratch/robot3.err")"
grep -q "motors stopped" "$scratch/robot3.err" || fail "the robot did not say it stopped"
grep -q "reconnect attempt 2 of 2 failed" "$scratch/robot3.err" || fail "no reconnect attempts"
[[ -e "$scratch/trace3.txt" ]] || fail "trace lost"
grep -v '^#' "$scratch/trace3.txt" | grep -q '^start_mission' || fail "the interrupted mission is not in the trace"

# 4. No DCM at all: exit 3 with a clear message.
code=0
timeout 30 "$musel" robot --scenario "$src/examples/robot/arena.yaml" --connect "127.0.0.1:$port" \
  2>"$scratch/robot4.err" >/dev/null || code=$?
[[ $code == 3 ]] || fail "robot without a DCM: exit $code, expected 3"
grep -q "127.0.0.1:$port" "$scratch/robot4.err" || fail "the error does not name the address"
echo "serve and robot over loopback: all checks passed"
