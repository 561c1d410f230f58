"""The GIL is released in long calls, and Ctrl-C interrupts those with a library callback."""
import os
import signal
import threading
import time

import pytest

import musel


def test_measure_releases_the_gil():
    chain = musel.random_chain(300_000, seed=3)
    done = threading.Event()
    result = {}

    def work():
        result["r"] = musel.measure(chain)
        done.set()

    t = threading.Thread(target=work)
    ticks = 0
    t.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    t.join()
    assert result["r"].converged
    # with the GIL held for the whole solve the loop could not have run
    assert ticks > 20


def test_ctrl_c_interrupts_synthesis():
    chain = musel.random_chain(200_000, successors=6, controllable_fraction=0.5, seed=4)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            musel.synthesize(chain, max_iterations=10_000)
    finally:
        timer.cancel()
    assert time.monotonic() - start < 30
    # the module still works afterwards
    assert musel.measure(musel.random_plant(5, 2, 1, 0.5, 1)).converged


def test_ctrl_c_interrupts_measure():
    # Gauss-Seidel on a chain whose costs sum close to 1: many sweeps, each checked for Ctrl-C
    # every 16th through measure_options::on_iteration.
    chain = musel.random_chain(1_000_000, seed=5)
    timer = threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            musel.measure(chain, solver="gauss-seidel", tol=1e-300, max_iterations=10_000_000)
    finally:
        timer.cancel()
    assert time.monotonic() - start < 30
    assert musel.measure(musel.random_plant(5, 2, 1, 0.5, 1)).converged
