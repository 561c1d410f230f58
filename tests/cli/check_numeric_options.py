#!/usr/bin/env python3
"""Every numeric option of every musel command has a range and refuses what is outside it.

For each command of `musel --help` and each option its --help shows with a numeric type (INT,
UINT, FLOAT), this checks that
  - the help line ends with the range: "(MIN to MAX)" or "(in [MIN, MAX])" (either end open);
  - -1, a number past 2^64, 1e400, "abc" and (for whole numbers) 1.5 are refused with exit code
    2 and one line on stderr, "musel: OPTION: 'VALUE' is not a ...";
  - the ends of the range that are in it are accepted (with --help, so nothing runs: options
    are checked before help is printed, so a refusal would still be exit 2).
Usage: check_numeric_options.py MUSEL
"""
import re
import subprocess
import sys

musel = sys.argv[1]
failures = []


def run(args):
    p = subprocess.run([musel] + args, capture_output=True, text=True, timeout=60,
                       stdin=subprocess.DEVNULL)
    return p.returncode, p.stdout, p.stderr


def commands():
    _, out, _ = run(["--help"])
    names, inside = [], False
    for line in out.splitlines():
        if line.startswith("Subcommands:"):
            inside = True
            continue
        if inside:
            m = re.match(r"^  (\S+)\s", line)
            if m:
                names.append(m.group(1))
            elif line.strip() and not line.startswith(" "):
                inside = False
    return names


OPTION = re.compile(r"^\s+((?:-\w,)?--[\w-]+)\s+(INT|UINT|FLOAT)\b(.*)$")
WHOLE = re.compile(r"\((\d+) to (\d+)\)\s*$")
REAL = re.compile(r"\(in ([\[(])([-+0-9.eE]+), ([-+0-9.eE]+)([\])])\)\s*$")

checked = 0
for cmd in commands():
    code, out, err = run([cmd, "--help"])
    if code != 0:
        failures.append(f"musel {cmd} --help: exit {code}")
        continue
    # Join continuation lines (long descriptions wrap) to their option line.
    lines = []
    for line in out.splitlines():
        if re.match(r"^\s+-", line) or not lines:
            lines.append(line)
        elif line.startswith(" " * 10) and lines:
            lines[-1] += " " + line.strip()
        else:
            lines.append(line)
    for line in lines:
        m = OPTION.match(line)
        if not m:
            continue
        names, kind, rest = m.groups()
        option = names.split(",")[-1]
        checked += 1
        whole = WHOLE.search(rest)
        real = REAL.search(rest)
        if kind in ("INT", "UINT") and not whole:
            failures.append(f"musel {cmd} {option}: --help shows no range '(MIN to MAX)': {line}")
        if kind == "FLOAT" and not real:
            failures.append(f"musel {cmd} {option}: --help shows no range '(in [MIN, MAX])': {line}")
        bad = ["-1", "99999999999999999999999", "1e400", "abc"]
        if kind != "FLOAT":
            bad.append("1.5")
        for value in bad:
            code, out, err = run([cmd, option, value])
            lines_err = err.splitlines()
            want = f"musel: {option}: '{value}' is not a "
            if code != 2 or len(lines_err) != 1 or not lines_err[0].startswith(want):
                failures.append(f"musel {cmd} {option} {value}: exit {code}, stderr {err!r} "
                                f"(expected exit 2 and one line starting {want!r})")
        good = []
        if whole:
            good = [whole.group(1), whole.group(2)]
        elif real:
            if real.group(1) == "[":
                good.append(real.group(2))
            if real.group(4) == "]":
                good.append(real.group(3))
        for value in good:
            code, out, err = run([cmd, option, value, "--help"])
            if code != 0:
                failures.append(f"musel {cmd} {option} {value} --help: exit {code}, stderr {err!r}"
                                " (the end of the range shown in --help is refused)")

if checked < 20:
    failures.append(f"only {checked} numeric options found: is the --help format still parsed?")
for f in failures:
    print(f)
print(f"{checked} numeric options checked, {len(failures)} failures")
sys.exit(1 if failures else 0)
