#!/usr/bin/env python3
"""With --json, a failing command prints one JSON object on stdout (docs/cli.md, "Errors").

Every command of `musel --help` that has --json is run with a failing input of its own (bad
input, exit 1; the DCM unreachable, exit 3) and with an unknown option (bad usage, exit 2).
Stdout must parse as exactly one JSON object {"ok": false, "error": {"message", "exit_code",
...}} whose exit_code is the process's, and stderr must still hold the one-line message.
A command with --json that has no case here fails the test.
Usage: check_json_failures.py MUSEL SOURCE_DIR
"""
import json
import os
import re
import subprocess
import sys
import tempfile

musel, source = sys.argv[1], sys.argv[2]
scratch = tempfile.mkdtemp(prefix="musel-json-failures-")
robot = "examples/robot/plant.yaml"

# One failing input per command: (arguments, expected exit code, expected location or None).
cases = {
    "info": (["info", "tests/cli/data/typo-event.yaml"], 1,
             {"file": "tests/cli/data/typo-event.yaml", "line": 13, "column": 16}),
    "measure": (["measure", "nosuch.yaml"], 1, {"file": "nosuch.yaml"}),
    "compose": (["compose", "nosuch.yaml"], 1, {"file": "nosuch.yaml"}),
    "supcon": (["supcon", "tests/cli/data/typo-event.yaml", "examples/wonham/small-factory.yaml"],
               1, {"line": 13}),
    "convert": (["convert", "nosuch.yaml", os.path.join(scratch, "out.yaml")], 1, None),
    "synthesize": (["synthesize", "examples/three-state-machine.yaml", "--costs", "nosuch.csv"],
                   1, {"file": "nosuch.csv"}),
    "compare": (["compare", "nosuch.yaml"], 1, None),
    "export": (["export", "nosuch.yaml", "-o", os.path.join(scratch, "x")], 1, None),
    "identify": (["identify", robot, "nosuch.txt"], 1, {"file": "nosuch.txt"}),
    "serve": (["serve", "--model", robot, "--costs", "nosuch.csv"], 1, None),
    "adapt-status": (["adapt-status", "127.0.0.1:1", "--timeout", "2"], 3, None),
    "simulate": (["simulate", "nosuch.yaml", robot], 1, None),
    "evaluate": (["evaluate", "nosuch.yaml", robot], 1, None),
    "paper": (["paper", "--robot", os.path.join(scratch, "none")], 2, None),
    "robot": (["robot", "--scenario", "examples/robot/arena.yaml", "--connect", "127.0.0.1:1",
               "--timeout", "2"], 3, None),
}


def run(args):
    return subprocess.run([musel] + args, capture_output=True, text=True, timeout=120,
                          cwd=source, stdin=subprocess.DEVNULL)


def commands():
    out = run(["--help"]).stdout
    names, inside = [], False
    for line in out.splitlines():
        if line.startswith("Subcommands:"):
            inside = True
            continue
        m = re.match(r"^  (\S+)\s", line)
        if inside and m:
            names.append(m.group(1))
    return names


failures = []
checked = 0


def check(cmd, args, want_code, where):
    global checked
    checked += 1
    p = run(args + ["--json"])
    what = "musel " + " ".join(args) + " --json"
    if p.returncode != want_code:
        failures.append(f"{what}: exit {p.returncode}, expected {want_code}")
    err = p.stderr.strip().splitlines()
    if not err or not err[-1].startswith("musel: "):
        failures.append(f"{what}: no 'musel: ...' line on stderr: {p.stderr!r}")
    try:
        j = json.loads(p.stdout)
    except json.JSONDecodeError as e:
        failures.append(f"{what}: stdout is not one JSON object ({e}): {p.stdout!r}")
        return
    if not isinstance(j, dict) or j.get("ok") is not False or not isinstance(j.get("error"), dict):
        failures.append(f"{what}: not {{\"ok\": false, \"error\": {{...}}}}: {j}")
        return
    e = j["error"]
    if not isinstance(e.get("message"), str) or not e["message"]:
        failures.append(f"{what}: error.message missing or empty: {j}")
    elif e["message"] not in p.stderr:
        failures.append(f"{what}: error.message {e['message']!r} is not the stderr line")
    if e.get("exit_code") != p.returncode:
        failures.append(f"{what}: error.exit_code {e.get('exit_code')} but the exit code is "
                        f"{p.returncode}")
    for key, value in (where or {}).items():
        if e.get(key) != value:
            failures.append(f"{what}: error.{key} is {e.get(key)!r}, expected {value!r}")


for cmd in commands():
    if "--json" not in run([cmd, "--help"]).stdout:
        continue
    if cmd not in cases:
        failures.append(f"musel {cmd} has --json but no failing case in {__file__}")
        continue
    args, code, where = cases[cmd]
    check(cmd, args, code, where)
    check(cmd, [cmd, "--no-such-option"], 2, None)

if checked < 20:
    failures.append(f"only {checked} cases ran: is the --help format still parsed?")
for f in failures:
    print(f)
print(f"{checked} failing runs with --json checked, {len(failures)} failures")
sys.exit(1 if failures else 0)
