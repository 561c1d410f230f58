#!/usr/bin/env python3
"""The command line's PETSc engines, against the local engine (tests/CMakeLists.txt).

    check_petsc_engine.py absent MUSEL            # a build without MUSEL_WITH_PETSC
    check_petsc_engine.py present MUSEL MPIRUN    # with it: mpirun -n 2 against one process

absent: `--engine petsc` (measure, synthesize) and `--engine mpi` (compose) are exit 2 with one
line naming -DMUSEL_WITH_PETSC=ON. present: on the robot plant and a two-component model, the
PETSc μ equals the local μ within the two certified bounds, the synthesised policy is the
local one, --per-rank writes every row exactly once, and the distributed composition has the
local one's counts. Exit 0 when all hold, 1 with a line per failure.
"""
import json
import os
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[2]
ROBOT = ROOT / "examples" / "robot" / "plant.yaml"
ROBOT_COSTS = ROOT / "examples" / "robot" / "costs.csv"
TWO = ROOT / "tests" / "data" / "yaml" / "two-component.yaml"
TWO_COSTS = ROOT / "tests" / "data" / "yaml" / "two-component-costs.csv"
failures = []
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_mpi_yield_when_idle="1", OMP_NUM_THREADS="1", MUSEL_PROGRESS="never")


def run(args, expect=0):
    p = subprocess.run(args, capture_output=True, text=True, env=ENV, timeout=240)
    if p.returncode != expect:
        failures.append(f"{' '.join(map(str, args))}: exit {p.returncode}, expected {expect}\n"
                        f"stdout: {p.stdout[-2000:]}\nstderr: {p.stderr[-2000:]}")
    return p


def check(cond, what):
    if not cond:
        failures.append(what)


def absent(musel):
    for args in (["measure", ROBOT, "--costs", ROBOT_COSTS, "--engine", "petsc"],
                 ["synthesize", ROBOT, "--costs", ROBOT_COSTS, "--engine", "petsc"],
                 ["compose", ROBOT, "--engine", "mpi"]):
        p = run([musel, *args], expect=2)
        lines = p.stderr.strip().splitlines()
        check(len(lines) == 1 and "-DMUSEL_WITH_PETSC=ON" in p.stderr and not p.stdout,
              f"{args[0]}: expected one line naming -DMUSEL_WITH_PETSC=ON, got {p.stderr!r}")


def present(musel, mpirun):
    mpi = [mpirun, "--oversubscribe", "-n", "2", musel]
    for model, costs in ((ROBOT, ROBOT_COSTS), (TWO, TWO_COSTS)):
        base = ["measure", model, "--costs", costs, "--tolerance", "1e-12", "--json"]
        local = json.loads(run([musel, *base]).stdout)
        p = run([*mpi, *base, "--engine", "petsc"])
        dist = json.loads(p.stdout) if p.returncode == 0 else None
        if dist is None:
            continue
        check(dist["states"] == local["states"], f"{model}: states differ")
        bound = local["solver"]["error_bound"] + dist["solver"]["error_bound"]
        worst = max(abs(a - b) for a, b in zip(local["mu"], dist["mu"]))
        check(len(dist["mu"]) == len(local["mu"]) and worst <= bound,
              f"{model}: petsc mu differs by {worst} > {bound}")
        check(dist["solver"]["max_row_sum"] == local["solver"]["max_row_sum"],
              f"{model}: tau differs")
        # Synthesis: the same policy.
        base = ["synthesize", model, "--costs", costs, "--json"]
        ls = json.loads(run([musel, *base]).stdout)
        p = run([*mpi, *base, "--engine", "petsc"])
        if p.returncode == 0:
            ds = json.loads(p.stdout)
            check(ds["enabled"] == ls["enabled"], f"{model}: the petsc policy differs")
            check(ds["converged"] and ds["certificate"] <= 1e-9,
                  f"{model}: petsc synthesis not certified: {ds['certificate']}")
            check(abs(ds["mu_initial"] - ls["mu_initial"]) <= 1e-9,
                  f"{model}: mu(initial) {ds['mu_initial']} against {ls['mu_initial']}")
    # Text output only from rank 0: one header line, as the local engine's.
    p = run([*mpi, "measure", ROBOT, "--costs", ROBOT_COSTS, "--engine", "petsc"])
    check(p.stdout.count(" states, ") == 1,
          f"measure text printed {p.stdout.count(' states, ')} headers (rank 0 only expected)")
    with tempfile.TemporaryDirectory() as tmp:
        csv = pathlib.Path(tmp) / "mu.csv"
        run([*mpi, "measure", ROBOT, "--costs", ROBOT_COSTS, "--engine", "petsc", "--per-rank",
             "--csv", csv])
        rows = []
        for r in (0, 1):
            part = pathlib.Path(f"{csv}.{r}")
            check(part.exists(), f"--per-rank: {part} missing")
            if part.exists():
                lines = part.read_text().splitlines()
                check(lines[0] == "state_index,mu,chi,error_bound", f"{part}: header {lines[0]}")
                rows += [int(x.split(",")[0]) for x in lines[1:]]
        local = json.loads(run([musel, "measure", ROBOT, "--costs", ROBOT_COSTS, "--json"]).stdout)
        check(sorted(rows) == list(range(len(local["mu"]))),
              "--per-rank: the ranks' rows are not every state exactly once")
        # Composition: the counts of the local product; the gathered YAML reads back.
        lc = json.loads(run([musel, "compose", ROBOT, "--json"]).stdout)
        out = pathlib.Path(tmp) / "product.yaml"
        p = run([*mpi, "compose", ROBOT, "--engine", "mpi", "-o", out, "--json"])
        if p.returncode == 0:
            dc = json.loads(p.stdout)
            check((dc["states"], dc["transitions"]) == (lc["states"], lc["transitions"]),
                  f"compose --engine mpi: {dc['states']}/{dc['transitions']} against "
                  f"{lc['states']}/{lc['transitions']}")
            check(dc["ranks"] == 2, "compose --engine mpi: not on 2 ranks")
            info = json.loads(run([musel, "info", out, "--json"]).stdout)
            check(info["states"] == lc["states"] and info["marked"] == lc["marked"],
                  "compose --engine mpi: the written product differs")
    # Usage: --per-rank without --engine petsc, and without --csv.
    run([musel, "measure", ROBOT, "--costs", ROBOT_COSTS, "--per-rank", "--csv", "x.csv"],
        expect=2)
    run([musel, "measure", ROBOT, "--costs", ROBOT_COSTS, "--engine", "petsc", "--per-rank"],
        expect=2)


def main():
    if len(sys.argv) < 3 or sys.argv[1] not in ("absent", "present"):
        print(__doc__, file=sys.stderr)
        return 2
    if sys.argv[1] == "absent":
        absent(sys.argv[2])
    else:
        present(sys.argv[2], sys.argv[3])
    for f in failures:
        print("FAIL:", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
