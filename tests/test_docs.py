"""Every public function and class has a docstring with a short example, and every example is
valid Python (the examples use names such as `f`, `xs` or `setup` from their context, so they are
parsed, not run; the README's code blocks run in `test_readme.py`)."""

from __future__ import annotations

import ast
import importlib
import inspect
import re
import textwrap

import pytest

PUBLIC_MODULES = ["smoothjax", "smoothjax.search", "smoothjax.render", "smoothjax.scenes",
                  "smoothjax.quality"]


def _public(module_name: str) -> list[tuple[str, object]]:
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None) or [n for n in dir(module) if not n.startswith("_")]
    out = []
    for name in names:
        obj = getattr(module, name)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and \
                getattr(obj, "__module__", "").startswith("smoothjax"):
            out.append((f"{module_name}.{name}", obj))
    return out


API = [item for m in PUBLIC_MODULES for item in _public(m)]


def test_the_public_api_is_found():
    names = {name for name, _ in API}
    assert {"smoothjax.smooth", "smoothjax.Policy", "smoothjax.search.search",
            "smoothjax.render.time_render", "smoothjax.quality.nelder_mead"} <= names
    assert len(API) > 90


@pytest.mark.parametrize("name,obj", API, ids=[name for name, _ in API])
def test_docstring_has_a_valid_example(name, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{name} has no docstring"
    blocks = re.findall(r"!!! Example\s*```python\n(.*?)```", doc, flags=re.S)
    assert blocks, f"{name}'s docstring has no '!!! Example' python block"
    for block in blocks:
        ast.parse(textwrap.dedent(block))
