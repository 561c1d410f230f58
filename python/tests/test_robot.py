"""The paper's application from Python (only when the module has musel::robot)."""
import json

import pytest

import musel
from conftest import example

pytestmark = pytest.mark.skipif(not musel.has_robot, reason="built without musel::robot")


def test_simulate_agrees_with_the_cli(cli, tmp_path):
    scenario, model = example("robot/scenario.yaml"), example("robot/plant.yaml")
    costs = example("robot/costs.csv")
    s1 = tmp_path / "S1.yaml"
    cli("supcon", model, example("robot/spec-s1.yaml"), "-o", s1)
    j = cli.json("simulate", scenario, model, "--supervisor", s1, "--costs", costs,
                 "--missions", 60, "--seed", 9)
    plant = musel.read(model)
    d = musel.simulate(scenario, plant, supervisor=s1, costs=costs, missions=60, seed=9)
    for key in ("seconds", "model", "scenario"):
        j.pop(key, None)
        d.pop(key, None)
    assert d == j
    # a Python supervisor value gives the same statistics as its file
    e = musel.simulate(scenario, plant, supervisor=musel.read(s1), costs=costs, missions=60,
                       seed=9)
    e.pop("seconds")
    e.pop("scenario")
    assert {k: v for k, v in e.items() if k != "name"} == \
        {k: v for k, v in d.items() if k != "name"}


def test_identify_by_simulation_and_synthesis():
    plant = musel.read(example("robot/plant.yaml"))
    costed = musel.identify_by_simulation(example("robot/scenario.yaml"), plant, missions=200,
                                          seed=5)
    assert costed.has_costs
    s = musel.synthesize(costed)
    assert s.converged


def test_paper_agrees_with_the_cli(cli, tmp_path):
    args = dict(seed=7, figures=False, adaptation=False, learn_missions=300)
    j = cli.json("paper", "--robot", example("robot"), "--out", tmp_path / "cli", "--seed", 7,
                 "--no-figures", "--no-adaptation", "--learn-missions", 300)
    d = musel.paper(out=tmp_path / "py", robot_dir=example("robot"), **args)

    def stable(x):
        # wall-clock figures, and the folder, differ between the two runs
        if isinstance(x, dict):
            return {k: stable(v) for k, v in x.items()
                    if k not in ("times", "seconds", "out", "table4", "files")
                    and not k.endswith("_seconds")}
        if isinstance(x, list):
            return [stable(v) for v in x]
        return x

    a, b = stable(d), stable(j)
    assert a.keys() == b.keys()
    for key in a:
        assert a[key] == b[key], key
    assert (tmp_path / "py" / "report.md").exists()
