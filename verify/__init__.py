"""verify: the documented name of uwcover's verifier, an alias of :mod:`uwcover_verify`.

``import verify`` and ``import uwcover_verify`` give the same module objects (``verify.holes``
*is* ``uwcover_verify.holes``), so classes, isinstance checks and monkeypatches agree. The real
package has a name no project's own module takes: a local ``verify.py`` on the path hides
this alias but not the verifier, which the pytest plugin and uwcover itself import as
``uwcover_verify``.

    verdict = verify.check(deployment, scene, resolution=1.0)
    verdict.passed, verdict.summary(), verdict.to_json()
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys

import uwcover_verify
from uwcover_verify import *  # noqa: F401,F403  (the alias re-exports the public API)
from uwcover_verify import __all__  # noqa: F401

_REAL = "uwcover_verify"


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Resolves ``verify.X`` to the already-importable ``uwcover_verify.X``, the same object."""

    def find_spec(self, fullname, path=None, target=None):
        if not fullname.startswith(__name__ + ".") or fullname == __name__ + ".__main__":
            return None  # ``python -m verify`` runs this folder's own __main__.py
        real = _REAL + fullname[len(__name__):]
        if importlib.util.find_spec(real) is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, self, is_package=False)

    def create_module(self, spec):
        return importlib.import_module(_REAL + spec.name[len(__name__):])

    def exec_module(self, module):
        # The real module has already run; executing it again would make a copy.
        pass


if not any(isinstance(f, _Alias) for f in sys.meta_path):
    sys.meta_path.insert(0, _Alias())
