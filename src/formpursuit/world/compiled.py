"""Optional compilation of the world's scalar forms with numba (``pip install 'formpursuit[fast]'``).

Beside a reference in this package there is, where the batched simulator's compiled kernel needs it, a
*scalar* form of the same equation: plain Python on floats and small arrays, in the reference's order of
operations, marked with :func:`scalar`.  Marking does nothing to the function: a robot, the default
simulator and every import of the core run without numba and never load it.  :func:`compile_all`, called
the first time a compiled kernel is asked for in a process, compiles every marked function (about 2 s)
and rebinds it, in every module that holds it, to its compiled form, so that compiled forms call compiled
forms; callers reach the kernel through its module (``kernel.advance``).  ``tests/test_kernels.py`` holds
the scalar forms to the references as Python (on every machine) and the compiled kernel's steps to the
numpy steps (where numba is installed).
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
    try:
        import numba
    except ImportError as exc:  # installed but unusable (e.g. built for another numpy)
        raise KernelUnavailable(f"numba is installed but does not import: {exc}") from exc

    # No on-disk cache: numba's cache checks only the compiled function's own file, so a kernel cached
    # before an edit of a scalar form it calls (in another module) would keep running the old equation.
    jitted = {name: numba.njit(nogil=True)(fn) for name, fn in _FORMS.items()}
    by_function = {id(fn): jitted[name] for name, fn in _FORMS.items()}
    modules = {name.rsplit(".", 1)[0] for name in _FORMS}
    for module_name in modules:
        namespace = vars(sys.modules[module_name])
        for key, value in list(namespace.items()):
            if id(value) in by_function:  # the form itself, or a module's imported name of it
                namespace[key] = by_function[id(value)]
    for name in _FORMS:  # every form's own name now refers to its compiled form
        module_name, attr = name.rsplit(".", 1)
        assert getattr(sys.modules[module_name], attr) is jitted[name], name
    _compiled = True


def is_compiled() -> bool:
    """Whether :func:`compile_all` has run in this process."""
    return _compiled


__all__ = ["AVAILABLE", "KernelUnavailable", "compile_all", "is_compiled", "python_form", "require", "scalar"]
