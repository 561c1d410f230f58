#!/usr/bin/env python3
"""The Python module's overhead (bench/README.md, "Python"): measure() on the 10⁶-state chain of
bench_measure from Python against the library call's own wall time, and building a 10⁶-transition
automaton from numpy arrays.

    PYTHONPATH=build/python python3 bench/bench_python.py [--repeat 7]
"""
import argparse
import os
import statistics
import time

import numpy as np

import musel


def bench_measure(n, repeat):
    chain = musel.random_chain(n, 10, 0.90, 0.99, 0.0, 2024)  # bench_measure's family
    py, cpp = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        r = musel.measure(chain, tol=1e-10)
        py.append(time.perf_counter() - t)
        cpp.append(r.seconds)  # the library's own wall time of the same call
        del r
    over = [p - c for p, c in zip(py, cpp)]
    print(f"measure, random_chain({n}, 10, 0.90, 0.99, 0, 2024), {chain.num_transitions} "
          f"transitions, {musel.measure(chain).solver}:")
    print(f"  Python call   min {min(py):.4f} s  median {statistics.median(py):.4f} s")
    print(f"  C++ measure() min {min(cpp):.4f} s  median {statistics.median(cpp):.4f} s")
    print(f"  overhead      min {min(over) * 1e3:.3f} ms  median "
          f"{statistics.median(over) * 1e3:.3f} ms  ({statistics.median(over) / statistics.median(cpp) * 100:.3f} %"
          " of the median call)")


def bench_build(states, per_state, repeat):
    m = states * per_state
    rng = np.random.default_rng(7)
    src = np.repeat(np.arange(states, dtype=np.int64), per_state)
    ev = np.tile(np.arange(per_state, dtype=np.int64), states)
    tgt = rng.integers(0, states, m)
    t = np.stack([src, ev, tgt], axis=1)
    costs = np.full(m, 0.9 / per_state)
    chi = rng.uniform(-1, 1, states)
    events = [(f"e{i}", i % 2 == 0) for i in range(per_state)]
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        g = musel.Automaton(states, events, t, costs=costs, chi=chi)
        times.append(time.perf_counter() - start)
        assert g.num_transitions == m
        del g
    print(f"Automaton(...) from numpy arrays: {states} states, {m} transitions, costs and chi:")
    print(f"  min {min(times):.4f} s  median {statistics.median(times):.4f} s")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--states", type=int, default=1_000_000)
    a = p.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}, OMP_NUM_THREADS="
          f"{os.environ.get('OMP_NUM_THREADS', '(unset)')}")
    bench_build(100_000, 10, a.repeat)
    bench_build(1_000_000, 1, a.repeat)
    bench_measure(a.states, a.repeat)


if __name__ == "__main__":
    main()
