"""The exceptions of musel (the C++ library's errors, translated by musel._core)."""


class ModelError(ValueError):
    """A model that is well-formed but invalid: nondeterminism, invalid costs, unknown names,
    out-of-range states, alphabets that do not fit. The message is the command line's."""


class ParseError(ValueError):
    """A file (or text) could not be read as a model, costs table, trace or policy.

    ``file``, ``line`` and ``column`` locate the first problem (line and column are 1-based,
    0 when unknown); ``diagnostics`` lists every one as (file, line, column, message)."""

    def __init__(self, message, file="", line=0, column=0, diagnostics=()):
        super().__init__(message)
        self.file = file
        self.line = line
        self.column = column
        self.diagnostics = list(diagnostics)


class DCMError(Exception):
    """The DCM refused a request: ``code`` is the protocol's error code (docs/protocol.md,
    "Errors"), ``message`` its text, ``reply`` the whole error reply (the session's unchanged
    state). Subclasses in musel.dcm name each code."""

    code = None

    def __init__(self, message, code=None, reply=None):
        super().__init__(message)
        if code is not None:
            self.code = code
        self.message = message
        self.reply = reply or {}


class DCMUnavailable(ConnectionError):
    """The DCM cannot be reached any more (refused, closed, timed out, or a reply that is not
    one): the link stays closed until reconnect()."""


for _cls in (ModelError, ParseError, DCMError, DCMUnavailable):
    _cls.__module__ = "musel"
del _cls
