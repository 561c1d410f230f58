"""musel.Automaton: building from Python, numpy views, file formats, bad input."""
import gc
import json
import os

import numpy as np
import pytest

import musel
from conftest import example


def three_state(**kw):
    return musel.Automaton(
        ["idle", "busy", "down"],
        [("a", True), "b", "f", ("r", True)],
        [("idle", "a", "busy", 0.5), ("busy", "b", "idle", 0.4),
         ("busy", "f", "down", 0.1), ("down", "r", "idle", 0.6)],
        chi=[0.2, 0, -1], name="machine", **kw)


def test_build_from_names_and_repr():
    g = three_state()
    assert repr(g) == "<Automaton 'machine' 3 states, 4 transitions, 4 events>"
    assert list(g.states) == ["idle", "busy", "down"]
    assert list(g.events) == ["a", "b", "f", "r"]
    assert list(g.controllable) == [True, False, False, True]
    assert g.initial == 0 and g.has_costs and len(g) == 3
    assert g.transitions.tolist() == [[0, 0, 1], [1, 1, 0], [1, 2, 2], [2, 3, 0]]
    assert g.costs.tolist() == [0.5, 0.4, 0.1, 0.6]
    assert g.chi.tolist() == [0.2, 0.0, -1.0]
    assert g.marked.tolist() == [True, False, True]
    assert g.next("busy", "f") == 2 and g.next("idle", "b") is None
    assert g.state_index("down") == 2 and g.event_index("r") == 3


def test_build_matches_the_model_file():
    g = three_state()
    f = musel.read(example("three-state-machine.yaml"))
    assert f.transitions.tolist() == g.transitions.tolist()
    assert f.costs.tolist() == g.costs.tolist()
    assert f.chi.tolist() == g.chi.tolist()
    assert repr(f) == "<Automaton 'machine' 3 states, 4 transitions, 4 events>"


def test_robot_plant_repr():
    g = musel.read(example("robot/plant.yaml"))
    assert repr(g) == "<Automaton 'robot' 92 states, 214 transitions, 21 events>"


def test_vectorised_build_from_arrays():
    rng = np.random.default_rng(3)
    n, m = 1000, 5000
    src = rng.integers(0, n, m)
    ev = np.arange(m) % 7
    # one transition per (source, event): make the sources distinct per event
    src = (np.arange(m) // 7) % n
    tgt = rng.integers(0, n, m)
    g = musel.Automaton(n, [f"e{i}" for i in range(7)], np.stack([src, ev, tgt], axis=1),
                        costs=np.full(m, 0.01))
    assert g.num_states == n and g.num_transitions == m
    assert not g.has_state_names
    assert g.states[5] == "5"
    # CSR order: by source, then event
    t = g.transitions
    assert np.all(np.diff(t[:, 0].astype(np.int64)) >= 0)


def test_views_are_zero_copy_and_read_only():
    g = three_state()
    for name in ("chi", "costs", "offsets", "targets", "transition_events"):
        a = getattr(g, name)
        assert a.base is not None, name
        assert not a.flags.owndata and not a.flags.writeable, name
        with pytest.raises(ValueError):
            a[0] = 0
    # the view shares memory with the automaton: two views of the same buffer
    assert np.shares_memory(g.chi, g.chi)
    assert g.targets.tolist() == [1, 0, 2, 0]
    assert g.transition_events.tolist() == [0, 1, 2, 3]
    assert g.offsets.tolist() == [0, 1, 3, 4]


def test_a_view_outlives_its_automaton():
    g = musel.random_plant(50, 4, 2, 0.6, 9)
    costs, chi, targets = g.costs, g.chi, g.targets
    expected = (costs.copy(), chi.copy(), targets.copy())
    del g
    gc.collect()
    # allocate a little so that freed memory would be reused
    junk = [np.ones(1000) for _ in range(100)]
    assert np.array_equal(costs, expected[0])
    assert np.array_equal(chi, expected[1])
    assert np.array_equal(targets, expected[2])
    del junk
    r = musel.measure(musel.read(example("three-state-machine.yaml")))
    mu = r.mu
    del r
    gc.collect()
    assert mu.tolist() == pytest.approx([15 / 77, -4 / 385, -68 / 77], abs=1e-15)


def test_with_costs_returns_a_new_automaton():
    g = three_state()
    old = g.costs
    h = g.with_costs([0.1, 0.2, 0.3, 0.4])
    assert h.costs.tolist() == [0.1, 0.2, 0.3, 0.4]
    assert g.costs.tolist() == [0.5, 0.4, 0.1, 0.6] == old.tolist()
    k = g.with_chi([1, 0, -0.5])
    assert k.chi.tolist() == [1, 0, -0.5]


def test_to_networkx():
    nx = pytest.importorskip("networkx")
    g = three_state().to_networkx()
    assert isinstance(g, nx.MultiDiGraph)
    assert g.number_of_nodes() == 3 and g.number_of_edges() == 4
    assert g.nodes[0]["name"] == "idle" and g.nodes[0]["initial"]
    assert g.edges[1, 2, "f"]["cost"] == 0.1
    assert g.edges[0, 1, "a"]["controllable"]


# ---- file formats -------------------------------------------------------------------------------

@pytest.mark.parametrize("ext", [".yaml", ".yml", ".json"])
def test_round_trip_model_formats(tmp_path, ext):
    g = musel.read(example("robot/plant.yaml"), costs=example("robot/costs.csv"))
    path = tmp_path / f"plant{ext}"
    g.write(path)
    h = musel.read(path)
    assert repr(h) == repr(g)
    assert list(h.states) == list(g.states)
    assert h.transitions.tolist() == g.transitions.tolist()
    assert h.costs.tolist() == g.costs.tolist()
    assert h.chi.tolist() == g.chi.tolist()
    assert h.marked.tolist() == g.marked.tolist()
    assert list(h.controllable) == list(g.controllable)


def test_round_trip_gen_keeps_the_structure(tmp_path):
    g = musel.read(example("wonham/small-factory.yaml"))
    g.write(tmp_path / "f.gen")
    h = musel.read(tmp_path / "f.gen")
    assert h.transitions.tolist() == g.transitions.tolist()
    assert h.marked.tolist() == g.marked.tolist()
    assert list(h.controllable) == list(g.controllable)
    assert musel.parse_gen(g.to_gen()).transitions.tolist() == g.transitions.tolist()


def test_round_trip_text_and_costs_csv(tmp_path):
    g = three_state()
    assert musel.parse(g.to_yaml()).costs.tolist() == g.costs.tolist()
    assert musel.parse(g.to_json()).transitions.tolist() == g.transitions.tolist()
    g.write_costs(tmp_path / "c.csv")
    bare = g.with_costs([0, 0, 0, 0])
    assert bare.with_costs_csv(tmp_path / "c.csv").costs.tolist() == g.costs.tolist()
    assert musel.measure(bare, costs=tmp_path / "c.csv").mu.tolist() == \
        musel.measure(g).mu.tolist()


def test_dot_export(tmp_path):
    g = three_state()
    g.write(tmp_path / "g.dot")
    text = (tmp_path / "g.dot").read_text()
    assert text.startswith("//") or "digraph" in text
    assert "digraph" in g.to_dot()


def test_policy_json_round_trip(tmp_path):
    plant = musel.read(example("robot/plant.yaml"), costs=example("robot/costs.csv"))
    s = musel.synthesize(plant)
    s.policy.write(tmp_path / "p.json")
    back = musel.read_supervisor(plant, tmp_path / "p.json")
    assert isinstance(back, musel.Policy)
    assert back == s.policy
    assert np.array_equal(back.enabled, s.policy.enabled)
    again = musel.Policy(plant, back.to_dict()["enabled"])
    assert again == s.policy
    assert json.loads(s.policy.to_json()) == s.policy.to_dict()


def test_read_components():
    parts = musel.read_components(example("robot/plant.yaml"))
    assert len(parts) == 3
    assert musel.compose(*parts).num_states == 92


# ---- errors -------------------------------------------------------------------------------------

def test_parse_error_is_located_like_the_cli(tmp_path, cli):
    bad = tmp_path / "bad.yaml"
    bad.write_text("musel: 1\nname: x\nevents:\n  - {name: a\n")
    with pytest.raises(musel.ParseError) as e:
        musel.read(bad)
    assert isinstance(e.value, ValueError)
    assert e.value.file == str(bad)
    assert e.value.line >= 4 and e.value.column > 0
    p = cli("info", bad, check=False)
    assert p.returncode == 1
    first = p.stderr.splitlines()[0]
    assert first == "musel: " + str(e.value).splitlines()[0]


def test_missing_file_is_a_parse_error(tmp_path):
    with pytest.raises(musel.ParseError) as e:
        musel.read(tmp_path / "nothing.yaml")
    assert "nothing.yaml" in e.value.file


def test_model_error_has_the_cli_message(tmp_path, cli):
    bad = tmp_path / "nondet.yaml"
    bad.write_text(
        "musel: 1\nname: n\nevents:\n  - {name: a}\nautomata:\n  - name: n\n    initial: p\n"
        "    states: [{name: p}, {name: q}]\n    transitions:\n      - [p, a, p]\n"
        "      - [p, a, q]\n")
    with pytest.raises((musel.ModelError, musel.ParseError)) as e:
        musel.read(bad)
    p = cli("info", bad, check=False)
    assert p.returncode == 1
    assert p.stderr.splitlines()[0] == "musel: " + str(e.value).splitlines()[0]


def test_bad_input_raises_clear_exceptions():
    events = [("a", True), "b"]
    with pytest.raises(TypeError, match="integers"):
        musel.Automaton(2, events, np.array([[0.0, 0.0, 1.0]]))
    with pytest.raises(ValueError, match="shape"):
        musel.Automaton(2, events, np.array([[0, 0]]))
    with pytest.raises(musel.ModelError, match="target state 5 out of range"):
        musel.Automaton(2, events, np.array([[0, 0, 5]]))
    with pytest.raises(musel.ModelError, match="source state -1 out of range"):
        musel.Automaton(2, events, np.array([[-1, 0, 1]]))
    with pytest.raises(musel.ModelError, match="event 9 out of range"):
        musel.Automaton(2, events, np.array([[0, 9, 1]]))
    with pytest.raises(musel.ModelError, match="unknown event 'zz'"):
        musel.Automaton(["p", "q"], events, [("p", "zz", "q")])
    with pytest.raises(musel.ModelError, match="unknown state 'r'"):
        musel.Automaton(["p", "q"], events, [("p", "a", "r")])
    with pytest.raises(TypeError):
        musel.Automaton(["p", "q"], events, [("p", 1.5, "q")])
    with pytest.raises(musel.ModelError, match="nondeterministic"):
        musel.Automaton(["p", "q"], events, [("p", "a", "q"), ("p", "a", "p")])
    with pytest.raises(musel.ModelError, match="outside"):
        musel.Automaton(["p", "q"], events, [("p", "a", "q")], chi=[2, 0])
    with pytest.raises(TypeError, match="numbers"):
        musel.Automaton(["p", "q"], events, [("p", "a", "q")], chi=["x", "y"])
    with pytest.raises(ValueError, match="shape"):
        musel.Automaton(["p", "q"], events, [("p", "a", "q")], chi=[0.1])
    with pytest.raises(musel.ModelError, match="initial"):
        musel.Automaton(["p", "q"], events, [("p", "a", "q")], initial=7)
    with pytest.raises(musel.ModelError, match="listed twice"):
        musel.Automaton(["p"], ["a", "a"], [])
    # negative and too large costs
    with pytest.raises(musel.ModelError):
        musel.Automaton(["p", "q"], events, [("p", "a", "q", -0.1)])
    with pytest.raises(musel.ModelError):
        musel.Automaton(["p", "q"], events, [("p", "a", "q", 0.7), ("p", "b", "p", 0.6)])
    with pytest.raises(musel.ModelError):
        musel.Automaton(["p", "q"], events, [("p", "a", "q", float("nan"))])
    g = three_state()
    with pytest.raises(musel.ModelError, match="costs given for"):
        g.with_costs([0.1])
    with pytest.raises(musel.ModelError):
        g.with_costs([-0.5, 0.1, 0.1, 0.1])
    with pytest.raises(musel.ModelError, match="out of range"):
        g.state_name(17)
    with pytest.raises(musel.ModelError, match="did you mean 'busy'"):
        g.state_index("bussy")
    with pytest.raises(musel.ModelError, match="unknown event"):
        g.next(0, "nope")
    with pytest.raises(TypeError):
        musel.measure("not an automaton")
    with pytest.raises(musel.ModelError):
        musel.measure(g, solver="newton")


def test_empty_automaton():
    g = musel.Automaton(0, [], np.zeros((0, 3), dtype=np.int64))
    assert g.num_states == 0 and g.initial is None
    assert g.chi.shape == (0,) and g.transitions.shape == (0, 3)
