"""``tin_refine/_core.pyi`` describes the compiled module exactly: every public function
of ``_core`` has a stub, every stub a function, with the same parameters, in the same
order, with the same defaults (compared with the signatures PyO3 records)."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

from tin_refine import _core

STUB = Path(__file__).resolve().parents[1] / "tin_refine" / "_core.pyi"


def _stubs() -> dict[str, ast.FunctionDef]:
    tree = ast.parse(STUB.read_text())
    return {node.name: node for node in tree.body if isinstance(node, ast.FunctionDef)}


def _compiled() -> dict[str, object]:
    return {
        name: obj
        for name, obj in vars(_core).items()
        if not name.startswith("_") and callable(obj) and not isinstance(obj, type)
    }


def test_every_function_has_a_stub_and_every_stub_a_function() -> None:
    assert sorted(_stubs()) == sorted(_compiled())


@pytest.mark.parametrize("name", sorted(_compiled()))
def test_the_stub_has_the_compiled_parameters(name: str) -> None:
    stub = _stubs().get(name)
    assert stub is not None, f"{name} has no stub"
    compiled = inspect.signature(_compiled()[name])
    args = stub.args.args
    required = "(required)"
    defaults = [None] * (len(args) - len(stub.args.defaults)) + list(stub.args.defaults)
    stubbed = [
        (a.arg, required if d is None else ast.literal_eval(d)) for a, d in zip(args, defaults)
    ]
    expected = [
        (p.name, required if p.default is inspect.Parameter.empty else p.default)
        for p in compiled.parameters.values()
    ]
    assert stubbed == expected
