"""The .pyi stubs describe exactly what the compiled module exports."""

import ast
import pathlib

import stepwise
from stepwise import _native

STUBS = pathlib.Path(stepwise.__file__).with_name("_native.pyi")


def stub_members():
    tree = ast.parse(STUBS.read_text())
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            out[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef) and n.name != "__init__"}
        elif isinstance(node, ast.FunctionDef):
            out[node.name] = None
    return out


def test_every_exported_name_has_a_stub_and_every_stub_exists():
    exported = {n for n in dir(_native) if not n.startswith("_")}
    assert set(stub_members()) == exported


def test_every_public_attribute_of_a_class_has_a_stub():
    for name, members in stub_members().items():
        if members is None or name == "StepwiseError":
            continue
        public = {m for m in dir(getattr(_native, name)) if not m.startswith("_")}
        assert members == public, name
