#!/usr/bin/env python3
"""Issue 12, items 19-20: a product past --max-states stops with a located error naming the
limit and how far it got, and writes nothing; progress appears on a terminal only (forced here
with MUSEL_PROGRESS=always, since ctest's stderr is a pipe), never in a pipe or with --quiet,
and its line is erased when the work ends.

usage: check_progress_and_limits.py MUSEL SCRATCH"""
import os
import subprocess
import sys

musel, scratch = sys.argv[1], sys.argv[2]
os.makedirs(scratch, exist_ok=True)
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


# Twelve ten-state cycles with their own events: a product of 10^12 states.
model = os.path.join(scratch, "twelve.yaml")
with open(model, "w") as f:
    f.write("musel: 1\nname: twelve\nevents:\n")
    for i in range(12):
        f.write(f"  - {{name: e{i}, controllable: true}}\n")
    f.write("automata:\n")
    for i in range(12):
        f.write(f"  - name: C{i}\n")
        f.write(f"    initial: s0\n    states: [{', '.join(f's{k}' for k in range(10))}]\n")
        f.write("    transitions:\n")
        for k in range(10):
            f.write(f"      - [s{k}, e{i}, s{(k + 1) % 10}]\n")


def run(args, env_extra=None):
    env = dict(os.environ)
    env.pop("MUSEL_PROGRESS", None)
    env.update(env_extra or {})
    # Bytes, decoded by hand: text mode would turn the progress line's \r into \n.
    r = subprocess.run([musel] + args, capture_output=True, env=env, timeout=300)
    r.stdout, r.stderr = r.stdout.decode(), r.stderr.decode()
    return r


# The limit: exit 1, one located line naming it and how far the product got.
r = run(["info", model, "--max-states", "400000"])
check(r.returncode == 1, f"info past --max-states exits 1 (got {r.returncode})")
check(r.stderr.startswith(f"musel: {model}: the composition has more than 400000 states"),
      f"the error names the file and the limit: {r.stderr!r}")
check("it stopped after exploring" in r.stderr and "of the 400000 states found" in r.stderr,
      f"the error says how far it got: {r.stderr!r}")
check(r.stderr.count("\n") == 1, f"one line: {r.stderr!r}")
check("\r" not in r.stderr, "no progress into a pipe")

out = os.path.join(scratch, "product.yaml")
r = run(["compose", model, "-o", out, "--max-states", "400000"])
check(r.returncode == 1, f"compose past --max-states exits 1 (got {r.returncode})")
check(not os.path.exists(out), "compose past the limit writes nothing")
check(not [n for n in os.listdir(scratch) if n.startswith(".")], "no temporary left")

# Progress on a "terminal": redrawn lines, then erased; the error after it on a clean line.
r = run(["info", model, "--max-states", "400000"], {"MUSEL_PROGRESS": "always"})
check("\rmusel: compose: states explored " in r.stderr, f"progress shown: {r.stderr[:200]!r}")
check("/s" in r.stderr and "found" in r.stderr, "progress has the rate and the states found")
check("\r\x1b[K" in r.stderr, "the progress line is erased at the end")
last = r.stderr.split("\r\x1b[K")[-1]
check(last.startswith(f"musel: {model}: the composition has more than 400000 states"),
      f"the error follows on a clean line: {last!r}")

r = run(["info", model, "--max-states", "400000", "--quiet"], {"MUSEL_PROGRESS": "always"})
check("\r" not in r.stderr, "--quiet shows no progress")
r = run(["info", model, "--max-states", "400000"], {"MUSEL_PROGRESS": "never"})
check("\r" not in r.stderr, "MUSEL_PROGRESS=never shows no progress")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("progress and limits: all checks passed")
