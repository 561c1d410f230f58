"""The DES control module's client (docs/protocol.md) over musel's tcp_link.

    >>> from musel.dcm import Client
    >>> with Client("127.0.0.1", port) as c:          # doctest: +SKIP
    ...     c.reset(7)
    ...     reply = c.event("start_mission")
    ...     reply["decision"]

Every request returns the reply as a dict. A request the DCM refuses raises a DCMError subclass
named after the protocol's error code (``UnknownEvent`` for ``unknown_event``, ...), with
``code``, ``message`` and the ``reply`` (the session's unchanged state); a DCM that cannot be
reached raises DCMUnavailable (a ConnectionError). Requests release the GIL.
"""

import json as _json

from . import _core
from ._errors import DCMError, DCMUnavailable

__all__ = ["Client", "DCMError", "DCMUnavailable", "error_class"]

#: The protocol's error codes (docs/protocol.md, "Errors").
CODES = (
    "parse_error", "not_an_object", "missing_field", "bad_field", "unknown_type",
    "unknown_event", "impossible_event", "disabled_event", "bad_offer", "line_too_long",
    "load_failed", "server_full", "not_adaptive", "unauthorized", "forbidden", "timeout",
    "shutting_down",
)

_classes = {}
for _code in CODES:
    _name = "".join(part.capitalize() for part in _code.split("_"))
    if _name == "ParseError":
        _name = "RequestParseError"  # not musel.ParseError, which is about files
    if _name == "Timeout":
        _name = "IdleTimeout"
    _classes[_code] = type(_name, (DCMError,), {"code": _code, "__module__": __name__,
                                                "__doc__": f"The DCM's '{_code}' error."})
    globals()[_name] = _classes[_code]
    __all__.append(_name)
del _code, _name


def error_class(code):
    """The exception class of an error code (DCMError for a code this version does not know)."""
    return _classes.get(code, DCMError)


def _raise_for(reply):
    if not reply.get("ok", False):
        code = reply.get("code") or reply.get("error")
        raise error_class(code)(reply.get("message") or str(code), code=code, reply=reply)
    return reply


class Client:
    """One session with a DCM server (`musel serve`) over TCP.

    Connecting reads the greeting (``greeting``, a dict). With ``token`` the client answers a
    server that asks for one (`musel serve --auth`); ``hello(token)`` sends one by hand.
    timeout: seconds a request may wait for its reply; connect_timeout: for connecting and the
    greeting."""

    def __init__(self, host, port, token=None, timeout=10.0, connect_timeout=5.0):
        self._link = _core.TcpLink(host, int(port), token or "", timeout, connect_timeout)
        self.host, self.port = host, int(port)

    # -- the session --------------------------------------------------------------------------
    @property
    def greeting(self):
        """The server's hello of this connection, as a dict."""
        return _json.loads(self._link.greeting())

    @property
    def session(self):
        """This session's number on the server."""
        return self._link.session()

    @property
    def connected(self):
        return self._link.connected()

    def request(self, message):
        """Sends one request (a dict, or a JSON line) and returns the reply as a dict, raising
        a DCMError subclass when it is an error."""
        line = message if isinstance(message, str) else _json.dumps(message)
        return _raise_for(_json.loads(self._link.request(line)))

    def hello(self, token=None):
        """The hello request: the greeting again, or, with a token, the full greeting of a
        server started with --auth (Unauthorized for a token it does not know)."""
        msg = {"type": "hello"}
        if token is not None:
            msg["token"] = token
        return self.request(msg)

    def reset(self, seed=0):
        """Starts a mission: the initial states, decisions drawn from `seed`."""
        return _raise_for(self._link.reset(int(seed)))

    def event(self, event, offered=None):
        """Reports an event (a finding, an outcome, or a command started); `offered`: the
        commands the robot can start now. Returns the state reply with the DCM's decision."""
        return _raise_for(self._link.report(str(event), list(offered or [])))

    def decide(self, offered=None):
        """Asks for a decision again at the current state."""
        return _raise_for(self._link.decide(list(offered or [])))

    def stats(self):
        """This session's and the server's counts."""
        return self.request({"type": "stats"})

    def load(self, supervisor=None, inline=None, name=None):
        """Loads a supervisor: a file name of the server's --supervisors folder, or `inline`
        text (a policy JSON, or a model; a Policy, Synthesis or Automaton is sent as its
        text), named `name`. Taken at each session's next reset. LoadFailed when refused."""
        if (supervisor is None) == (inline is None):
            raise ValueError("load: give exactly one of supervisor (a file name) and inline")
        msg = {"type": "load"}
        if supervisor is not None:
            msg["supervisor"] = str(supervisor)
        else:
            from . import Automaton, Policy, Synthesis

            if isinstance(inline, Synthesis):
                inline = inline.policy
            if isinstance(inline, Policy):
                inline = inline.to_json()
            elif isinstance(inline, Automaton):
                inline = inline.to_yaml()
            msg["inline"] = str(inline)
            if name is not None:
                msg["name"] = str(name)
        return self.request(msg)

    def adaptation(self, states=True):
        """The adaptation state of a server started with --adapt (NotAdaptive otherwise)."""
        return self.request({"type": "adaptation", "states": bool(states)})

    def ping(self):
        return self.request({"type": "ping"})

    def probe(self):
        """Whether the server is still there (pings when the session has been idle)."""
        return self._link.probe()

    def close(self):
        """Says bye and closes; the client can reconnect()."""
        self._link.close()

    def reconnect(self):
        """A new connection (a new session at the initial state)."""
        self._link.reconnect()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        state = "connected" if self.connected else "closed"
        return f"<musel.dcm.Client {self.host}:{self.port} session {self.session}, {state}>"
