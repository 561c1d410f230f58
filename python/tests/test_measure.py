"""The measure, composition, supcon and synthesis from Python: exact answers, the CLI's answers,
scipy's answers."""
import numpy as np
import pytest

import musel
from conftest import example

THREE_STATE_MU = [15 / 77, -4 / 385, -68 / 77]
# tests/test_measure.cpp: the counterexample with everything enabled.
COUNTEREXAMPLE_MU = [-2 / 11, 10 / 11, 9 / 22, -12 / 11]


def test_three_state_machine_exact():
    g = musel.Automaton(["idle", "busy", "down"], [("a", True), "b", "f", ("r", True)],
                        [("idle", "a", "busy", 0.5), ("busy", "b", "idle", 0.4),
                         ("busy", "f", "down", 0.1), ("down", "r", "idle", 0.6)],
                        chi=[0.2, 0, -1])
    r = musel.measure(g)
    assert r.mu.tolist() == pytest.approx(THREE_STATE_MU, abs=1e-15)
    assert r.solver == "direct" and r.converged and r.error_bound < 1e-14
    assert r.iterations == 0 and r.max_row_sum == pytest.approx(0.6)
    for solver in ("gauss-seidel", "bicgstab"):
        s = musel.measure(g, solver=solver, tol=1e-13)
        assert s.solver in (solver, "gauss-seidel") and s.converged
        assert s.mu.tolist() == pytest.approx(THREE_STATE_MU, abs=1e-12)
        assert s.error_bound <= 1e-13


def test_mu_is_the_librarys_buffer():
    r = musel.measure(musel.read(example("three-state-machine.yaml")))
    assert r.mu.base is not None and not r.mu.flags.owndata
    assert r.mu.dtype == np.float64 and r.mu.flags.c_contiguous


def test_counterexample_exact():
    g = musel.read(example("counterexample.yaml"))
    assert musel.measure(g).mu.tolist() == pytest.approx(COUNTEREXAMPLE_MU, abs=1e-15)
    optimal = musel.synthesize(g)
    assert optimal.mu_initial == pytest.approx(-2 / 11, abs=1e-15)
    assert optimal.converged and optimal.certificate <= 1e-9
    paper = musel.synthesize(g, rule="paper")
    assert paper.mu_initial == pytest.approx(-54 / 55, abs=1e-15)
    assert paper.policy.enabled_at("q0") == ["a"]
    assert paper.certificate > 0.1  # how far the paper's rule is from optimal
    single = musel.synthesize(g, single=True)
    assert single.mu_initial == pytest.approx(-9 / 22, abs=1e-15)
    assert single.policy.enabled_at("q0") == ["b"]
    # the closed loop of the paper's policy measures the same
    loop = paper.closed_loop
    assert musel.measure(loop).mu[loop.initial] == pytest.approx(-54 / 55, abs=1e-15)
    assert musel.evaluate(g, paper.policy).mu[0] == pytest.approx(-54 / 55, abs=1e-15)


def test_wonham_examples_sizes():
    for plant, spec, sizes in (("small-factory", "small-factory-spec", (9, 24, 12, 24)),
                               ("transfer-line", "transfer-line-spec", (8, 28, 28, 65))):
        g = musel.read(example(f"wonham/{plant}.yaml"))
        k = musel.read(example(f"wonham/{spec}.yaml"))
        assert (g.num_states, g.num_transitions) == sizes[:2]
        s, p_state, s_state = musel.supcon(g, k, origin=True)
        assert (s.num_states, s.num_transitions) == sizes[2:]
        assert p_state.shape == (s.num_states,) and s_state.shape == (s.num_states,)


def test_compose_and_reachability():
    parts = musel.read_components(example("wonham/small-factory.yaml"))
    m1, m2 = parts[0], parts[1]
    g, origin = musel.compose(m1, m2, origin=True)
    assert g.num_states == 9 and origin.shape == (9, 2)
    assert g.states[0] == "idle|idle"
    assert musel.trim(g).num_states == 9
    acc, where = musel.accessible(g, origin=True)
    assert acc.num_states == 9 and where.tolist() == list(range(9))
    assert musel.coaccessible(g).num_states == 9
    unnamed = musel.compose([m1, m2], name_states=False)
    assert not unnamed.has_state_names
    with pytest.raises(musel.ModelError):
        musel.compose(m1, m2, max_states=3)


def test_measure_agrees_with_the_cli(cli):
    cases = [(example("three-state-machine.yaml"), None),
             (example("counterexample.yaml"), None),
             (example("robot/plant.yaml"), example("robot/costs.csv"))]
    for model, costs in cases:
        args = ["measure", model] + (["--costs", costs] if costs else [])
        j = cli.json(*args)
        g = musel.read(model, costs=costs)
        r = musel.measure(g, tol=1e-12)
        assert j["mu"] == r.mu.tolist()  # identical, not close
        assert j["states"] == list(g.states)
        assert j["solver"]["method"] == r.solver
        assert j["solver"]["error_bound"] == r.error_bound
        assert r.report()["method"] == j["solver"]["method"]


@pytest.mark.parametrize("rule", ["optimal", "paper"])
def test_synthesize_agrees_with_the_cli(cli, tmp_path, rule):
    model, costs = example("robot/plant.yaml"), example("robot/costs.csv")
    loop_file = tmp_path / "loop.yaml"
    j = cli.json("synthesize", model, "--costs", costs, "--rule", rule, "-o", loop_file)
    g = musel.read(model, costs=costs)
    s = musel.synthesize(g, rule=rule)
    assert s.policy.to_dict()["enabled"] == j["enabled"]
    assert s.mu.tolist() == j["mu"]
    assert s.certificate == j["certificate"] and s.converged == j["converged"]
    d = s.to_dict()
    for key in ("rule", "convention", "enabled", "mu", "states", "certificate", "converged"):
        assert d[key] == j[key], key
    assert len(s.iterations) == len(j["iterations"])
    cli_loop = musel.read(loop_file)
    assert cli_loop.transitions.tolist() == s.closed_loop.transitions.tolist()
    assert cli_loop.costs.tolist() == s.closed_loop.costs.tolist()


def test_supcon_agrees_with_the_cli(cli, tmp_path):
    out = tmp_path / "s1.yaml"
    cli("supcon", example("robot/plant.yaml"), example("robot/spec-s1.yaml"), "-o", out)
    s = musel.supcon(musel.read(example("robot/plant.yaml")),
                     musel.read(example("robot/spec-s1.yaml")))
    c = musel.read(out)
    assert (s.num_states, s.num_transitions) == (c.num_states, c.num_transitions)
    assert list(s.states) == list(c.states)
    assert s.transitions.tolist() == c.transitions.tolist()


def test_compare_agrees_with_the_cli(cli, tmp_path):
    model, costs = example("robot/plant.yaml"), example("robot/costs.csv")
    s1 = tmp_path / "S1.yaml"
    cli("supcon", model, example("robot/spec-s1.yaml"), "-o", s1)
    j = cli.json("compare", model, s1, "--costs", costs, "--open-loop", "--optimal")
    g = musel.read(model, costs=costs)
    p = musel.compare(g, s1, open_loop=True, optimal=True)
    assert [x["mu_initial"] for x in p["supervisors"]] == \
        [x["mu_initial"] for x in j["supervisors"]]
    assert p["dominance"] == j["dominance"]
    # the same with Python values instead of files
    sup = musel.read(s1)
    opt = musel.synthesize(g)
    q = musel.compare(g, sup, opt, names=["S1", "optimal"])
    assert [x["mu_initial"] for x in q["supervisors"]] == \
        [x["mu_initial"] for x in j["supervisors"]][1:]


def test_transition_matrix_agrees_with_spsolve():
    import scipy.sparse
    import scipy.sparse.linalg

    for seed in range(1, 9):
        g = musel.random_plant(60, 5, 2, 0.5, seed)
        pi = musel.transition_matrix(g)
        assert isinstance(pi, scipy.sparse.csr_matrix) and pi.shape == (60, 60)
        assert np.allclose(np.asarray(pi.sum(axis=1)).ravel(), musel.total_costs(g))
        a = scipy.sparse.identity(60, format="csc") - pi.tocsc()
        mu = scipy.sparse.linalg.spsolve(a, np.array(g.chi))
        r = musel.measure(g)
        assert np.max(np.abs(mu - r.mu)) < 1e-12
    chain = musel.random_chain(2000, seed=5)
    a = scipy.sparse.identity(2000, format="csc") - musel.transition_matrix(chain).tocsc()
    mu = scipy.sparse.linalg.spsolve(a, np.array(chain.chi))
    r = musel.measure(chain, tol=1e-11)
    assert r.solver == "bicgstab"
    assert np.max(np.abs(mu - r.mu)) <= max(r.error_bound, 1e-11) * 1.01


def test_measure_errors():
    g = musel.read(example("wonham/small-factory.yaml"))  # no costs
    with pytest.raises(musel.ModelError):
        musel.measure(g)
    with pytest.raises(musel.ModelError):
        musel.transition_matrix(g)
    with pytest.raises(musel.ModelError):
        musel.measure(g, costs=np.full(g.num_transitions, -0.1))
    with pytest.raises(TypeError):
        musel.measure(g, costs=np.array(["a"] * g.num_transitions))
    with pytest.raises(ValueError):
        musel.measure(g, costs=np.zeros(3))
    with pytest.raises(ValueError):
        musel.synthesize(g, rule="paper", single=True)
    with pytest.raises(musel.ModelError):
        musel.synthesize(musel.read(example("counterexample.yaml")), rule="best")
