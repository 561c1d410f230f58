#!/usr/bin/env python3
"""The worked session of docs/python.md: the three-state machine of docs/theory.md built in
Python and measured (μ = (15/77, −4/385, −68/77)), then the robot of the paper loaded,
identified costs applied, the μ-optimal supervisor synthesised and compared with the paper's
rule and with S1. `make test` runs it (the ctest python_example).

    PYTHONPATH=build/python python3 examples/python/session.py [--plot mu.png]

With --plot (and matplotlib installed: Debian python3-matplotlib) it draws μ of the robot's
states, open plant against the optimum.
"""
import argparse
import pathlib
import sys
from fractions import Fraction

import numpy as np

import musel

EXAMPLES = pathlib.Path(__file__).resolve().parents[1]


def three_state_machine():
    g = musel.Automaton(
        ["idle", "busy", "down"],
        [("a", True), "b", "f", ("r", True)],
        [("idle", "a", "busy", 0.5), ("busy", "b", "idle", 0.4),
         ("busy", "f", "down", 0.1), ("down", "r", "idle", 0.6)],
        chi=[0.2, 0, -1], name="machine")
    print(g)
    r = musel.measure(g)
    print(f"mu = {r.mu}  ({r.solver}, certified error <= {r.error_bound:.2g})")
    exact = [Fraction(15, 77), Fraction(-4, 385), Fraction(-68, 77)]
    print("as fractions:", [str(Fraction(x).limit_denominator(1000)) for x in r.mu])
    assert all(abs(x - float(e)) < 1e-15 for x, e in zip(r.mu, exact)), r.mu
    return g


def robot(plot):
    plant = musel.read(EXAMPLES / "robot" / "plant.yaml", costs=EXAMPLES / "robot" / "costs.csv")
    print(plant)
    open_loop = musel.measure(plant)
    best = musel.synthesize(plant)
    paper = musel.synthesize(plant, rule="paper")
    q0 = plant.initial
    print(f"mu(initial): open plant {open_loop.mu[q0]:.6f}, paper's rule "
          f"{paper.mu_initial:.6f}, optimum {best.mu_initial:.6f} "
          f"(certificate {best.certificate:.1e}, {len(best.iterations)} evaluations)")
    print(best.policy)
    for state in list(best.policy.to_dict()["enabled"])[:4]:
        print(f"  {state}: {best.policy.enabled_at(state)}")
    s1 = musel.supcon(musel.read(EXAMPLES / "robot" / "plant.yaml"),
                      musel.read(EXAMPLES / "robot" / "spec-s1.yaml"))
    table = musel.compare(plant, s1, best, names=["S1", "optimal"], open_loop=True)
    for row in table["supervisors"]:
        print(f"  {row['name']:<8} mu(initial) = {row['mu_initial']:.6f}")
    assert best.mu_initial >= max(r["mu_initial"] for r in table["supervisors"]) - 1e-9
    assert np.all(best.mu >= open_loop.mu - 1e-9)  # the optimum dominates state by state
    if plot:
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            print("--plot: matplotlib is not installed (Debian: python3-matplotlib); no plot")
            return
        order = np.argsort(best.mu)
        plt.figure(figsize=(8, 3.5))
        plt.plot(open_loop.mu[order], ".", label="open plant")
        plt.plot(best.mu[order], ".", label="optimal supervisor")
        plt.xlabel("state (by optimal mu)")
        plt.ylabel("mu")
        plt.legend()
        plt.tight_layout()
        plt.savefig(plot)
        print(f"plot written to {plot}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", help="draw mu of the robot's states into this PNG")
    args = parser.parse_args()
    three_state_machine()
    robot(args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
