"""Optional compilation of the world's scalar forms with numba (``pip install 'formpursuit[fast]'``).

Beside a reference in this package there is, where the batched simulator's compiled kernel needs it, a
*scalar* form of the same equation: plain Python on floats and small arrays, in the reference's order of
operations, marked with :func:`scalar`.  Marking does nothing to the function: a robot, the default
simulator and every import of the core run without numba and never load it.  :func:`compile_all`, called
the first time a compiled kernel is asked for, compiles every marked function (machine code, cached on
disk) and rebinds it, in every module that holds it, to its compiled form, so that compiled forms call
compiled forms.  ``tests/test_equations.py`` holds the scalar forms to the references, both as Python
(on every machine) and compiled (where numba is installed).
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

_FORMS: dict[str, Callable[..., Any]] = {}
"""``module.name`` -> the Python function of every scalar form."""

_compiled = False

AVAILABLE = importlib.util.find_spec("numba") is not None
"""Whether numba is installed (checked without importing it)."""


def scalar(fn: F) -> F:
    """Mark ``fn`` as a scalar form (registered for :func:`compile_all`; returned unchanged)."""
    _FORMS[f"{fn.__module__}.{fn.__name__}"] = fn
    return fn


def python_form(fn: Callable[..., Any]) -> Callable[..., Any]:
    """The Python function of a scalar form, compiled or not (what the tests run without numba)."""
    return getattr(fn, "py_func", fn)


class KernelUnavailable(RuntimeError):
    """A compiled kernel was asked for where numba is not installed."""


def require() -> None:
    """A clear error when a compiled kernel is asked for without numba."""
    if not AVAILABLE:
        raise KernelUnavailable(
            "the compiled kernel needs numba: pip install 'formpursuit[fast]' (or numba==0.68.1)"
        )


def compile_all() -> None:
    """Compile every scalar form and rebind each module's names of them to the compiled ones (once)."""
    global _compiled
    if _compiled:
        return
    require()
    import numba

    jitted = {name: numba.njit(cache=True, nogil=True)(fn) for name, fn in _FORMS.items()}
    by_function = {id(fn): jitted[name] for name, fn in _FORMS.items()}
    modules = {name.rsplit(".", 1)[0] for name in _FORMS}
    for module_name in modules:
        namespace = vars(sys.modules[module_name])
        for key, value in list(namespace.items()):
            if id(value) in by_function:  # the form itself, or a module's imported name of it
                namespace[key] = by_function[id(value)]
    _compiled = True


def is_compiled() -> bool:
    """Whether :func:`compile_all` has run in this process."""
    return _compiled


__all__ = ["AVAILABLE", "KernelUnavailable", "compile_all", "is_compiled", "python_form", "require", "scalar"]
