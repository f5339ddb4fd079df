"""Two griffe extensions for the API reference (mkdocs.yml names them).

- NamedDefaults: a parameter whose default is a named constant (``repair_rounds: int =
  DEFAULT_REPAIR_ROUNDS``) is shown with the constant's value, as ``inspect.signature`` gives
  it (``repair_rounds: int = 10``); the rest of the signature is griffe's, read from the source.
- SphinxRoles: the docstrings' Sphinx roles (``:func:`load```) shown as code.
"""
from __future__ import annotations

import ast
import re
import importlib
import inspect

import griffe


class NamedDefaults(griffe.Extension):
    def on_function_instance(self, *, func: griffe.Function, **kwargs) -> None:
        named = [p for p in func.parameters if isinstance(p.default, (griffe.ExprName, griffe.ExprAttribute))]
        if not named or func.module.path.endswith("__main__"):
            return
        try:
            owner = importlib.import_module(func.module.path)
            for part in func.path[len(func.module.path) + 1:].split("."):
                owner = getattr(owner, part)
            runtime = inspect.signature(owner).parameters
        except (ImportError, AttributeError, TypeError, ValueError):
            return
        for p in named:
            if p.name in runtime and runtime[p.name].default is not inspect.Parameter.empty:
                text = repr(runtime[p.name].default)
                try:
                    ast.literal_eval(text)
                except (ValueError, SyntaxError):
                    continue  # not a literal (an object): the name says more
                p.default = text


#: Sphinx roles in the docstrings (``:func:`load```, ``:class:`~uwcover.errors.InputError```):
#: shown as code, the name as the role's text gives it (after ``~``, the last part).
_ROLE = re.compile(r":(?:py:)?(?:func|class|mod|meth|attr|data|exc|obj|const):`(~?)([^`]+)`")


def _code(match: re.Match) -> str:
    name = match.group(2)
    return f"`{name.rsplit('.', 1)[-1] if match.group(1) else name}`"


class SphinxRoles(griffe.Extension):
    def on_object(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(_code, obj.docstring.value)
