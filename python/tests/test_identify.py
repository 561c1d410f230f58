"""Identification from Python: lists or trace files, against the CLI and the true costs."""
import numpy as np
import pytest

import musel
from conftest import example


def test_identify_walks_recovers_the_costs():
    g = musel.read(example("three-state-machine.yaml"))
    walks = musel.sample_walks(g, 4000, seed=11)
    assert all(isinstance(e, str) for e in walks[0])
    id_ = musel.identify(g, walks, theta=0.0, restart_each_line=True)
    assert id_.missions == 4000 and id_.events == sum(len(w) for w in walks)
    assert np.max(np.abs(id_.costs - g.costs)) < 0.05
    assert id_.visits.dtype == np.uint64 and id_.visits.base is not None
    assert np.all(id_.epsilon < 0.1)
    assert id_.plant.has_costs and id_.unvisited.size == 0
    # the estimate measures close to the truth
    assert musel.measure(id_.plant).mu[0] == pytest.approx(15 / 77, abs=0.05)


def test_identify_lines_and_unmodelled_events():
    g = musel.read(example("three-state-machine.yaml"))
    id_ = musel.identify(g, ["a b a f r", "a x b"], theta=0.01)
    assert id_.missions == 2
    u = id_.unmodelled
    assert len(u) == 1 and u[0]["event"] == "x" and not u[0]["in_alphabet"]
    assert u[0]["state"] == "busy" and u[0]["first_line"] == 2
    assert id_.to_dict()["unmodelled_events"] == 1
    with pytest.raises(TypeError):
        musel.identify(g, [["a", 3]])
    with pytest.raises(musel.ModelError):
        musel.identify(g, ["a"], theta=1.5)
    with pytest.raises(musel.ModelError, match="did you mean"):
        musel.identify(g, ["a"], track=[("idle", "aa")])


def test_identify_file_agrees_with_the_cli(cli, tmp_path):
    model, traces = example("robot/plant.yaml"), example("robot/sample-traces.txt")
    out = tmp_path / "costs.csv"
    j = cli.json("identify", model, traces, "-o", out)
    plant = musel.read(model)
    id_ = musel.identify(plant, traces)
    d = id_.to_dict()
    for key in ("model", "traces", "output"):
        j.pop(key, None)
    # The CLI adds its --unvisited choice and how many states fell back to it.
    assert j.pop("fallback") == "uniform"
    assert j.pop("fallback_states") == len(d["unvisited"])
    assert d == j
    assert id_.plant.costs_csv() == out.read_text()
    # lists of lists give the same answer as the file
    same = musel.identify(plant, musel.read_traces(traces))
    assert same.costs.tolist() == id_.costs.tolist()
    assert same.visits.tolist() == id_.visits.tolist()
    assert id_.worst_epsilon == pytest.approx(
        musel.hoeffding_epsilon(id_.min_visits, 0.05))


def test_trace_files_round_trip(tmp_path):
    walks = [["a", "b"], ["a", "f", "r"]]
    musel.write_traces(tmp_path / "t.txt", walks)
    assert musel.read_traces(tmp_path / "t.txt") == walks
    with pytest.raises(musel.ParseError) as e:
        musel.read_traces(tmp_path / "missing.txt")
    assert e.value.file.endswith("missing.txt")


def test_hoeffding():
    assert musel.hoeffding_visits(0.02, 0.05) == 4612
    assert musel.hoeffding_epsilon(4612, 0.05) == pytest.approx(0.02, abs=1e-4)
