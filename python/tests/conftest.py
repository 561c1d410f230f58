"""Shared fixtures of the Python tests (run by ctest: python_*; see python/CMakeLists.txt)."""
import json
import os
import pathlib
import subprocess

import pytest

SOURCE = pathlib.Path(os.environ.get("MUSEL_SOURCE_DIR",
                                     pathlib.Path(__file__).resolve().parents[2]))
EXAMPLES = SOURCE / "examples"
CLI = os.environ.get("MUSEL_CLI")


def example(relative):
    return str(EXAMPLES / relative)


@pytest.fixture
def cli():
    """Runs `musel ARGS... --json` and returns the parsed object (skips without the CLI)."""
    if not CLI:
        pytest.skip("MUSEL_CLI not set (the musel command line was not built)")

    def run(*args, check=True):
        p = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True, timeout=120)
        if check and p.returncode != 0:
            raise AssertionError(f"musel {' '.join(map(str, args))} failed ({p.returncode}):\n"
                                 f"{p.stderr}")
        return p

    def run_json(*args):
        return json.loads(run(*args, "--json").stdout)

    run.json = run_json
    return run
