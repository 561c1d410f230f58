#!/usr/bin/env bash
# A write interrupted by a signal leaves no temporary file (docs/cli.md, "Output files"):
#  1. SIGTERM to `musel compose ... -o out.yaml` while it writes: the process ends by the
#     signal and no .out.yaml.tmp.PID.N is left;
#  2. kill -9 while it writes leaves one (nothing can catch SIGKILL): the next write to the same
#     file removes it, since its PID no longer runs.
# Usage: check_signal_temporaries.sh MUSEL SCRATCH
set -u
musel=$1
scratch=$2
rm -rf "$scratch"
mkdir -p "$scratch"
fail() { echo "FAIL: $*"; exit 1; }

# Five independent cycles of 14 states: 14^5 = 537824 product states, a large file to write.
model=$scratch/cycles.yaml
{
  echo "musel: 1"
  echo "name: cycles"
  echo "events:"
  for c in 1 2 3 4 5; do echo "  - {name: e$c, controllable: true}"; done
  echo "automata:"
  for c in 1 2 3 4 5; do
    echo "  - name: c$c"
    echo "    initial: s0"
    echo "    states: [$(for i in $(seq 0 13); do printf 's%d%s' "$i" "$([ "$i" -lt 13 ] && echo ', ')"; done)]"
    echo "    transitions:"
    for i in $(seq 0 13); do echo "      - [s$i, e$c, s$(( (i + 1) % 14 ))]"; done
  done
} > "$model"

# Starts a compose in the background and waits until its temporary file exists.
start_compose() {
  "$musel" compose "$model" -o "$scratch/out.yaml" > /dev/null 2> "$scratch/compose.err" &
  pid=$!
  for _ in $(seq 1 6000); do
    if compgen -G "$scratch/.out.yaml.tmp.*" > /dev/null; then return 0; fi
    kill -0 "$pid" 2> /dev/null || break
    sleep 0.01
  done
  fail "no temporary file appeared while compose ran ($(cat "$scratch/compose.err"))"
}

# 1. SIGTERM.
start_compose
kill -TERM "$pid"
wait "$pid"
code=$?
[ "$code" -eq 143 ] || fail "compose after SIGTERM exited $code, expected 143 (killed by SIGTERM)"
if compgen -G "$scratch/.out.yaml.tmp.*" > /dev/null; then
  fail "SIGTERM left a temporary file: $(ls -a "$scratch")"
fi
[ -e "$scratch/out.yaml" ] && fail "SIGTERM left a (partial?) out.yaml"

# 2. kill -9, then the next write to out.yaml sweeps the stale temporary.
start_compose
kill -KILL "$pid"
wait "$pid" 2> /dev/null
compgen -G "$scratch/.out.yaml.tmp.*" > /dev/null || fail "kill -9 left no temporary (test setup)"
"$musel" convert "$(dirname "$0")/../../examples/three-state-machine.yaml" "$scratch/out.yaml" \
  > /dev/null || fail "the write after kill -9 failed"
if compgen -G "$scratch/.out.yaml.tmp.*" > /dev/null; then
  fail "the next write did not remove the stale temporary: $(ls -a "$scratch")"
fi
echo "no temporary left after SIGTERM; the one kill -9 left was swept by the next write"
