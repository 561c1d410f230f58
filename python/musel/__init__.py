"""musel: μ-selection of behaviour over discrete-event models (docs/python.md).

Automata, synchronous composition, supcon, the signed language measure μ = (I − Π)⁻¹χ,
μ-optimal synthesis, identification of event costs from traces, every file format, the DES
control module's client and, when the robot library is built, the paper's simulator and report.
A thin layer over musel's C++ library: every computation is one library call, made without the
GIL; results are numpy arrays over the library's own buffers where it has one.

    >>> import musel
    >>> g = musel.Automaton(["idle", "busy", "down"],
    ...                     [("a", True), "b", "f", ("r", True)],
    ...                     [("idle", "a", "busy", 0.5), ("busy", "b", "idle", 0.4),
    ...                      ("busy", "f", "down", 0.1), ("down", "r", "idle", 0.6)],
    ...                     chi=[0.2, 0, -1])
    >>> musel.measure(g).mu * 385
    array([  75.,   -4., -340.])
"""

import os as _os

import numpy as _np

from ._errors import DCMError, DCMUnavailable, ModelError, ParseError
from . import _core
from ._core import (
    Automaton,
    Identification,
    MeasureResult,
    Policy,
    Restriction,
    Synthesis,
    closed_loop,
    evaluate,
    hoeffding_epsilon,
    hoeffding_visits,
    monte_carlo,
    parse,
    parse_gen,
    permissive,
    random_chain,
    random_plant,
    read,
    read_components,
    read_supervisor,
    read_traces,
    sample_walks,
    total_costs,
    validate_costs,
    write_traces,
)

__all__ = [
    "Automaton", "Identification", "MeasureResult", "Policy", "Synthesis", "DCMError",
    "DCMUnavailable", "ModelError", "ParseError", "accessible", "closed_loop", "coaccessible",
    "compare", "compose", "evaluate", "has_robot", "hoeffding_epsilon", "hoeffding_visits",
    "identify", "measure", "monte_carlo", "parse", "parse_gen", "permissive", "random_chain",
    "random_plant", "read", "read_components", "read_supervisor", "read_traces",
    "sample_walks", "supcon", "synthesize", "total_costs", "transition_matrix", "trim",
    "validate_costs", "write_traces",
]

#: True when the module was built with musel::robot (simulate, identify_by_simulation, paper).
has_robot = bool(_core.has_robot)

_U32_MAX = 2**32 - 1


def _is_path(x):
    return isinstance(x, (str, bytes, _os.PathLike))


# ---- building automata -------------------------------------------------------------------------

def _integers(a, what):
    if a.dtype.kind not in "iu":
        raise TypeError(f"{what} must be integers, got an array of {a.dtype}")
    return a


def _floats(values, size, what):
    a = _np.asarray(values)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"{what} must be numbers, got an array of {a.dtype}")
    if a.shape != (size,):
        raise ValueError(f"{what}: expected shape ({size},), got {a.shape}")
    return _np.ascontiguousarray(a, dtype=_np.float64)


def _bools(values, size, what):
    a = _np.asarray(values)
    if a.dtype.kind != "b":
        raise TypeError(f"{what} must be booleans, got an array of {a.dtype}")
    if a.shape != (size,):
        raise ValueError(f"{what}: expected shape ({size},), got {a.shape}")
    return _np.ascontiguousarray(a)


def _check_range(values, limit, what, kind):
    if values.size == 0:
        return
    bad = _np.flatnonzero((values < 0) | (values >= limit))
    if bad.size:
        k = int(bad[0])
        raise ModelError(f"transition {k}: {what} {int(values[k])} out of range ({limit} {kind})")


def _automaton_init(self, states, events, transitions, *, chi=None, costs=None, marked=None,
                    initial=0, controllable=None, alphabet=None, name=""):
    """Builds an automaton in one call (no per-transition work in Python for arrays).

    states: the number of states, or their names.
    events: names, (name, controllable) pairs, or a dict {name: controllable}.
    transitions: an (m, 3) integer array [source, event, target] of indices (the fast path), or
        triples/quadruples (source, event, target[, cost]) of names or indices.
    chi: χ per state (default 0); costs: π̃ per transition, in the order given; marked: per state
        (default χ ≠ 0); initial: index or name (None: no initial state); controllable: names
        (or a bool array) of the controllable events when `events` does not say; alphabet:
        names of the events it synchronises on (default: every listed event).
    """
    # States.
    if isinstance(states, (int, _np.integer)):
        n, state_names = int(states), None
        if n < 0:
            raise ValueError("states: a negative number of states")
    else:
        state_names = [str(s) for s in states]
        n = len(state_names)
    # Events.
    if isinstance(events, dict):
        event_names = [str(e) for e in events]
        flags = [bool(c) for c in events.values()]
    else:
        event_names, flags = [], []
        for e in events:
            if isinstance(e, str):
                event_names.append(e)
                flags.append(False)
            else:
                e_name, e_flag = e
                event_names.append(str(e_name))
                flags.append(bool(e_flag))
    event_index = {e: i for i, e in enumerate(event_names)}
    if controllable is not None:
        if isinstance(controllable, _np.ndarray) and controllable.dtype.kind == "b":
            flags = list(_bools(controllable, len(event_names), "controllable"))
        else:
            for e in controllable:
                if e not in event_index:
                    raise ModelError(f"controllable: unknown event '{e}'")
                flags[event_index[e]] = True
    in_alphabet = _np.ones(len(event_names), dtype=bool)
    if alphabet is not None:
        in_alphabet[:] = False
        for e in alphabet:
            if e not in event_index:
                raise ModelError(f"alphabet: unknown event '{e}'")
            in_alphabet[event_index[e]] = True
    # Transitions.
    listed_costs = None
    if isinstance(transitions, _np.ndarray) and transitions.dtype.kind not in "OU":
        t = _integers(transitions, "transitions")
        if t.size == 0:
            t = t.reshape(0, 3)
        if t.ndim != 2 or t.shape[1] != 3:
            raise ValueError(f"transitions: expected shape (m, 3), got {t.shape}")
        src, ev, tgt = t[:, 0], t[:, 1], t[:, 2]
    else:
        state_index = {s: i for i, s in enumerate(state_names or [])}

        def state_of(x, k):
            if isinstance(x, str):
                if x not in state_index:
                    raise ModelError(f"transition {k}: unknown state '{x}'")
                return state_index[x]
            if isinstance(x, (bool, float, _np.floating)):
                raise TypeError(f"transition {k}: a state must be a name or an index, got {x!r}")
            return int(x)

        def event_of(x, k):
            if isinstance(x, str):
                if x not in event_index:
                    raise ModelError(f"transition {k}: unknown event '{x}'")
                return event_index[x]
            if isinstance(x, (bool, float, _np.floating)):
                raise TypeError(f"transition {k}: an event must be a name or an id, got {x!r}")
            return int(x)

        rows, row_costs = [], []
        for k, tr in enumerate(transitions):
            tr = tuple(tr)
            if len(tr) not in (3, 4):
                raise ValueError(f"transition {k}: expected (source, event, target[, cost])")
            rows.append((state_of(tr[0], k), event_of(tr[1], k), state_of(tr[2], k)))
            row_costs.append(float(tr[3]) if len(tr) == 4 else None)
        if any(c is not None for c in row_costs):
            if costs is not None:
                raise ValueError("costs given twice: in the transitions and as costs=")
            listed_costs = [0.0 if c is None else c for c in row_costs]
        arr = _np.array(rows, dtype=_np.int64).reshape(-1, 3)
        src, ev, tgt = arr[:, 0], arr[:, 1], arr[:, 2]
    m = len(src)
    _check_range(src, n, "source state", "states")
    _check_range(tgt, n, "target state", "states")
    _check_range(ev, len(event_names), "event", "events")
    if n > _U32_MAX - 1:
        raise ModelError("too many states")
    src = _np.ascontiguousarray(src, dtype=_np.uint32)
    ev = _np.ascontiguousarray(ev, dtype=_np.uint32)
    tgt = _np.ascontiguousarray(tgt, dtype=_np.uint32)
    if listed_costs is not None:
        costs = listed_costs
    cost_array = None if costs is None else _floats(costs, m, "costs")
    chi_array = _np.zeros(n) if chi is None else _floats(chi, n, "chi")
    marked_array = None if marked is None else _bools(marked, n, "marked")
    if initial is None:
        initial_index = -1
    elif isinstance(initial, str):
        if state_names is None or initial not in state_names:
            raise ModelError(f"initial: no state '{initial}'")
        initial_index = state_names.index(initial)
    else:
        initial_index = int(initial)
        if n == 0 and initial_index == 0:
            initial_index = -1
        elif not 0 <= initial_index < n:
            raise ModelError(f"initial state {initial_index} out of range ({n} states)")
    built = Automaton._build(str(name), state_names, n, event_names,
                             _np.array(flags, dtype=bool).reshape(len(event_names)), in_alphabet,
                             src, ev, tgt, cost_array, chi_array, marked_array, initial_index)
    _core_init(self, built)


# The C++ class's own __init__ is a copy constructor; the Python one normalises its arguments
# and hands the arrays to Automaton._build.
_core_init = Automaton.__init__
Automaton.__init__ = _automaton_init


def _to_networkx(self):
    """The automaton as a networkx.MultiDiGraph: nodes are state indices (attributes name, chi,
    marked, initial), edges carry key = event name, event, controllable and cost. Needs
    networkx (Debian: python3-networkx)."""
    try:
        import networkx
    except ImportError as e:  # pragma: no cover - depends on the machine
        raise ImportError("to_networkx needs networkx (Debian: apt-get install "
                          "python3-networkx)") from e
    g = networkx.MultiDiGraph(name=self.name)
    names, chi, marked = self.states, self.chi, self.marked
    for s in range(self.num_states):
        g.add_node(s, name=str(names[s]), chi=float(chi[s]), marked=bool(marked[s]),
                   initial=(s == self.initial))
    events, flags = self.events, self.controllable
    costs = self.costs
    for k, (s, e, t) in enumerate(self.transitions.tolist()):
        g.add_edge(s, t, key=str(events[e]), event=str(events[e]), controllable=bool(flags[e]),
                   cost=None if costs is None else float(costs[k]))
    return g


Automaton.to_networkx = _to_networkx


def _with(plant, costs):
    if costs is None:
        return plant
    if _is_path(costs):
        return plant.with_costs_csv(costs)
    return plant.with_costs(_floats(costs, plant.num_transitions, "costs"))


# ---- composition, reachability, supcon ---------------------------------------------------------

def compose(*automata, name_states=True, separator="|", max_states=0, origin=False):
    """Synchronous composition G1 ‖ … ‖ Gn (accessible states only; events shared by several
    alphabets synchronise, others interleave; χ is the clamped sum, marked iff all are; costs
    are not carried). With origin=True also the (n, k) array of component states of every
    result state. Ctrl-C interrupts it (checked every 65536 states)."""
    if len(automata) == 1 and isinstance(automata[0], (list, tuple)):
        automata = tuple(automata[0])
    return _core._compose(list(automata), name_states, separator, max_states, origin)


def _restriction(fn, g, origin):
    r = fn(g)
    return (r.automaton, r.origin) if origin else r.automaton


def accessible(g, origin=False):
    """The accessible part (with origin=True also the original state of every result state)."""
    return _restriction(_core._accessible, g, origin)


def coaccessible(g, origin=False):
    """The coaccessible part: states from which a marked state is reachable."""
    return _restriction(_core._coaccessible, g, origin)


def trim(g, origin=False):
    """Accessible and coaccessible; empty when nothing is marked."""
    return _restriction(_core._trim, g, origin)


def supcon(plant, spec, origin=False):
    """supcon(G, K): the trim automaton marking the supremal controllable sublanguage of
    Lm(G) ∩ Lm(K) with respect to L(G) (events of G that K does not mention are self-looped in
    K). Empty when that sublanguage is empty. With origin=True also the (plant, spec) states of
    every supervisor state."""
    sup, p, s = _core._supcon(plant, spec)
    return (sup, p, s) if origin else sup


# ---- the measure -------------------------------------------------------------------------------

def measure(plant, costs=None, solver="auto", tol=1e-10, max_iterations=100000):
    """μ = (I − Π)⁻¹χ for every state of `plant` (docs/theory.md §2).

    costs: None (the plant's own), an array parallel to plant.transitions, or a costs CSV file.
    solver: "auto", "direct", "gauss-seidel" or "bicgstab"; tol: the certified error target of
    the iterative solvers. Returns a MeasureResult: mu (numpy, the library's buffer),
    error_bound, iterations, solver, status, residual. Raises ModelError for invalid costs.
    Not interruptible by Ctrl-C (the solvers have no per-iteration callback)."""
    return _core._measure(_with(plant, costs), solver, tol, max_iterations)


def transition_matrix(plant, costs=None):
    """Π as a scipy.sparse.csr_matrix (n × n): Π[q, q'] the summed cost of the events from q
    to q'. μ solves (I − Π)μ = χ."""
    import scipy.sparse

    g = _with(plant, costs)
    if not g.has_costs:
        raise ModelError(f"'{g.name}' has no event costs")
    n = g.num_states
    m = scipy.sparse.csr_matrix(
        (_np.array(g.costs), _np.array(g.targets, dtype=_np.int64),
         _np.array(g.offsets, dtype=_np.int64)), shape=(n, n))
    m.sum_duplicates()
    return m


# ---- synthesis and comparison ------------------------------------------------------------------

def synthesize(plant, rule="optimal", convention="redistribute", single=False,
               allow_deadlock=False, tolerance=1e-9, max_iterations=1000, solver="auto",
               costs=None):
    """The μ-maximising supervisor (docs/synthesis.md): rule "optimal" (exact policy iteration,
    with a certificate of optimality) or "paper" (Section IV as published); convention
    "redistribute" or "selfloop"; single: one controllable event per state. Returns a Synthesis:
    policy, closed_loop, mu, certificate, converged, iterations, to_dict() (the JSON of `musel
    synthesize --json`). Ctrl-C interrupts it between policy evaluations."""
    if rule == "paper" and (single or allow_deadlock):
        raise ValueError("single and allow_deadlock apply to rule 'optimal' only")
    return _core._synthesize(_with(plant, costs), rule, convention, single, allow_deadlock,
                             tolerance, max_iterations, solver)


def compare(plant, *supervisors, names=None, convention="redistribute", open_loop=False,
            optimal=False, paper=False, tolerance=1e-9, costs=None):
    """Closed loops of one plant side by side (`musel compare --json`): each supervisor (a
    Policy, a Synthesis, a supervisor Automaton or a file) measured, every pair compared state
    by state along common strings. Returns {"supervisors": [...], "dominance": [...]}."""
    sups, labels = [], []
    for i, s in enumerate(supervisors):
        if isinstance(s, Synthesis):
            s = s.policy
        sups.append(s)
        if isinstance(s, Policy):
            labels.append(f"policy{i + 1}")
        elif isinstance(s, Automaton):
            labels.append(s.name or f"supervisor{i + 1}")
        else:
            labels.append("")  # as the CLI names it: the automaton's name, else the file's stem
    if names is not None:
        labels = [str(x) for x in names]
        if len(labels) != len(sups):
            raise ValueError(f"{len(labels)} names for {len(sups)} supervisors")
    return _core._compare(_with(plant, costs), sups, labels, convention, open_loop, optimal,
                          paper, tolerance)


# ---- identification ----------------------------------------------------------------------------

def identify(plant, traces, theta=0.01, alpha=0.05, restart_each_line=False,
             fallback="uniform", track=()):
    """Event costs π̃ estimated from traces (docs/identify.md): `traces` is a trace file, or a
    list of missions (each a list of event names, or a line of names separated by blanks).
    Returns an Identification: plant (with the costs), costs, visits, counts, epsilon (the
    Hoeffding accuracy per state at confidence 1 − alpha), unmodelled, unvisited, to_dict()."""
    if _is_path(traces):
        traces = _os.fspath(traces)
    return _core._identify(plant, traces, theta, alpha, restart_each_line, fallback,
                           [tuple(t) for t in track])


# ---- the robot application (musel::robot) ------------------------------------------------------

if has_robot:
    __all__ += ["simulate", "identify_by_simulation", "paper"]

    def simulate(scenario, plant, supervisor=None, costs=None, missions=400, seed=1,
                 convention="redistribute"):
        """Timed stochastic missions of the robot's scenario with a supervisor (a Policy, a
        Synthesis, an Automaton or a file; None: the open plant) in the loop: the dict of
        `musel simulate --json` (Table III's row, unmodelled events). `costs` (CSV file or
        array) gives μ at the initial state."""
        if isinstance(supervisor, Synthesis):
            supervisor = supervisor.policy
        costed = None if costs is None else _with(plant, costs)
        return _core._simulate(_os.fspath(scenario), plant, supervisor, costed, missions, seed,
                               convention)

    def identify_by_simulation(scenario, plant, missions=1200, seed=2005, theta=0.01):
        """The plant with costs identified from `missions` open-plant missions of the
        simulator (the paper's identification)."""
        return _core._identify_by_simulation(_os.fspath(scenario), plant, missions, seed, theta)

    def paper(out=None, robot_dir="examples/robot", seed=2004, engine="simulator", threads=2,
              figures=True, adaptation=True, learn_missions=None, stationary_missions=None):
        """The paper's experiment end to end (docs/paper.md): the dict that `musel paper --json`
        prints. out: the folder for report.md, CSVs and figures (None: nothing is written).
        Ctrl-C interrupts it at the next progress report of the calling thread's stage."""
        return _core._paper(_os.fspath(robot_dir), "" if out is None else _os.fspath(out), seed,
                            engine, threads, figures, adaptation, learn_missions,
                            stationary_missions)

from . import dcm  # noqa: E402  (after _core: the client needs the errors above)
