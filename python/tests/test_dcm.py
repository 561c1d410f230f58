"""musel.dcm.Client against a real `musel serve` process on an ephemeral port."""
import os
import re
import select
import socket
import subprocess
import time

import pytest

import musel
from musel import dcm
from conftest import CLI, example

pytestmark = pytest.mark.skipif(not CLI, reason="MUSEL_CLI not set (no musel command line)")

ROBOT_TOKEN = "robot-token-0123456789abcdef"
OPERATOR_TOKEN = "operator-token-0123456789abcdef"


def serve(*args):
    """Starts `musel serve ... --port 0` and returns (process, port) once it listens."""
    p = subprocess.Popen([CLI, "serve", "--model", example("robot/plant.yaml"), "--costs",
                          example("robot/costs.csv"), "--port", "0", *map(str, args)],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    deadline = time.monotonic() + 20
    line = ""
    while time.monotonic() < deadline:
        ready, _, _ = select.select([p.stdout], [], [], 0.1)
        if ready:
            line = p.stdout.readline()
            break
    m = re.search(r"listening on 127\.0\.0\.1:(\d+)", line)
    if not m:
        p.kill()
        raise AssertionError(f"musel serve did not start: {line!r}")
    return p, int(m.group(1))


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("supervisors")
    plant = musel.read(example("robot/plant.yaml"), costs=example("robot/costs.csv"))
    musel.synthesize(plant).policy.write(folder / "opt.json")
    p, port = serve("--supervisors", folder)
    yield port
    p.terminate()
    p.wait(10)


def test_a_mission(server):
    with dcm.Client("127.0.0.1", server) as c:
        g = c.greeting
        assert g["protocol"] == 1 and g["model"] == "robot" and g["type"] == "hello"
        assert c.session >= 1
        r = c.reset(42)
        assert r["ok"] and r["state"] == 0 and r["state_name"] == "base|full|ok"
        r = c.event("start_mission")
        assert r["state_name"] == "searching|full|ok" and r["decision"] is None
        r = c.event("battery_medium")
        assert set(r["enabled"]) == {"abort_mission", "ignore_anomaly"}
        assert r["decision"] in r["enabled"]
        r = c.decide(offered=["abort_mission"])
        assert r["decision"] == "abort_mission"
        s = c.stats()
        assert s["type"] == "stats" and s["session"]["events"] == 2
        assert c.hello()["type"] == "hello"
        assert c.ping()["type"] == "pong"
        assert c.probe()


def test_error_codes_become_exceptions(server):
    with dcm.Client("127.0.0.1", server) as c:
        c.reset(1)
        with pytest.raises(dcm.UnknownEvent) as e:
            c.event("find_enemi")
        assert e.value.code == "unknown_event" and isinstance(e.value, musel.DCMError)
        assert "did you mean 'find_enemy'" in e.value.message
        assert e.value.reply["state"] == 0  # unchanged
        with pytest.raises(dcm.ImpossibleEvent) as e:
            c.event("win_fight")
        assert e.value.code == "impossible_event"
        with pytest.raises(dcm.BadOffer):
            c.decide(offered=["fight"])
        with pytest.raises(dcm.NotAdaptive):
            c.adaptation()
        with pytest.raises(dcm.LoadFailed):
            c.load("no-such.yaml")
        with pytest.raises(dcm.RequestParseError):
            c.request("{not json")
        with pytest.raises(dcm.UnknownType):
            c.request({"type": "evnt"})
        with pytest.raises(dcm.BadField):
            c.request({"type": "reset", "seed": -3})
        # the session goes on after every refusal
        assert c.reset(2)["ok"]
        assert dcm.error_class("something_new") is musel.DCMError


def test_load_by_name_and_inline(server):
    plant = musel.read(example("robot/plant.yaml"), costs=example("robot/costs.csv"))
    s1 = musel.supcon(musel.read(example("robot/plant.yaml")),
                      musel.read(example("robot/spec-s1.yaml")))
    with dcm.Client("127.0.0.1", server) as c:
        r = c.load("opt.json")
        assert r["type"] == "loaded" and r["generation"] >= 2
        r = c.load(inline=musel.synthesize(plant, rule="paper"), name="S*")
        assert r["supervisor"] == "S*"
        r = c.load(inline=s1)
        assert r["type"] == "loaded"
        with pytest.raises(ValueError):
            c.load()


def test_a_dcm_that_is_gone():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(musel.DCMUnavailable):
        dcm.Client("127.0.0.1", port, connect_timeout=2)
    p, port = serve()
    c = dcm.Client("127.0.0.1", port, timeout=2)
    c.reset(1)
    p.kill()
    p.wait(10)
    with pytest.raises(musel.DCMUnavailable):
        for _ in range(3):
            c.event("start_mission")
            time.sleep(0.05)
    assert not c.connected


def test_tokens(tmp_path):
    tokens = tmp_path / "tokens.yaml"
    tokens.write_text(f"musel-auth: 1\ntokens:\n  - {{name: r1, role: robot, token: {ROBOT_TOKEN}}}\n"
                      f"  - {{name: op, role: operator, token: {OPERATOR_TOKEN}}}\n")
    os.chmod(tokens, 0o600)
    p, port = serve("--auth", tokens)
    try:
        with dcm.Client("127.0.0.1", port, token=ROBOT_TOKEN) as c:
            assert c.greeting["role"] == "robot"
            assert c.reset(3)["ok"]
            with pytest.raises(dcm.Forbidden):
                c.adaptation()
        with dcm.Client("127.0.0.1", port, token=OPERATOR_TOKEN) as c:
            r = c.hello(OPERATOR_TOKEN)
            assert r["role"] == "operator" and r["name"] == "op"
            assert c.stats()["server"] is not None
        with pytest.raises(musel.DCMUnavailable, match="needs a token"):
            dcm.Client("127.0.0.1", port)
        with pytest.raises((musel.DCMUnavailable, dcm.Unauthorized)):
            dcm.Client("127.0.0.1", port, token="wrong-token-wrong-token")
    finally:
        p.terminate()
        p.wait(10)
