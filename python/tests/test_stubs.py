"""The .pyi stubs name everything the package exports, and every export has a docstring."""
import ast
import pathlib

import musel
from musel import dcm

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "musel"


def stub_names(name):
    tree = ast.parse((PACKAGE / name).read_text())
    out = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            out.add(node.target.id)
        elif isinstance(node, ast.ImportFrom):
            out.update(a.asname or a.name for a in node.names)
    return out


def test_the_stubs_cover_the_exports():
    assert set(musel.__all__) <= stub_names("__init__.pyi")
    assert set(dcm.__all__) <= stub_names("dcm.pyi")


def test_every_export_has_a_docstring():
    for name in musel.__all__:
        obj = getattr(musel, name)
        if callable(obj):
            assert obj.__doc__ and obj.__doc__.strip(), name
    for cls in (musel.Automaton, musel.Synthesis, musel.Identification, musel.MeasureResult):
        for attr in ("__init__",) if cls is musel.Automaton else ():
            assert getattr(cls, attr).__doc__
    assert (PACKAGE / "py.typed").exists()
