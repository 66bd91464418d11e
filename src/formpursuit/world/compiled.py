"""Optional compilation of the world's scalar forms with numba (``pip install 'formpursuit[fast]'``).

Beside a reference in the core there is, where a compiled kernel needs it, a *scalar* form of the same
equation: plain Python on floats and small arrays, in the reference's order of operations, marked with
:func:`scalar`.  Marking does nothing to the function: a robot, the default simulator and every import of
the core run without numba and never load it.  :func:`resolve` picks a kernel by name; the first time a
compiled kernel is asked for in a process, :func:`compile_all` compiles every marked function (numba
compiles each on its first call, about 2 s for a kernel) and rebinds it, in every module that holds it, to
its compiled form, so that compiled forms call compiled forms; callers reach a kernel through its module
(``kernel.advance``).  Two kernels are made of them: the batched simulator's step
(:mod:`formpursuit.sim.kernel`) and the expert's rollout cost (:mod:`formpursuit.policies.cost_kernel`).
``tests/test_kernels.py`` and ``tests/test_cost_kernel.py`` hold the scalar forms to the references as
Python (on every machine) and the compiled kernels to the numpy paths (where numba is installed).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

_FORMS: dict[str, Callable[..., Any]] = {}
"""``module.name`` -> the Python function of every scalar form."""

_JITTED: dict[str, Callable[..., Any]] = {}
"""``module.name`` -> the compiled form, for every form :func:`compile_all` has compiled."""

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
    """Compile every scalar form not compiled yet and rebind each module's names of them to the compiled ones.

    Forms registered after an earlier call (a kernel module imported later, e.g. the expert's after the
    simulator's) are compiled by the next call; the ones compiled before are kept.
    """
    global _compiled
    if _compiled and _JITTED.keys() == _FORMS.keys():
        return
    require()
    try:
        import numba
    except ImportError as exc:  # installed but unusable (e.g. built for another numpy)
        raise KernelUnavailable(f"numba is installed but does not import: {exc}") from exc

    # No on-disk cache: numba's cache checks only the compiled function's own file, so a kernel cached
    # before an edit of a scalar form it calls (in another module) would keep running the old equation.
    for name, fn in _FORMS.items():
        if name not in _JITTED:
            _JITTED[name] = numba.njit(nogil=True)(fn)
    by_function = {id(fn): _JITTED[name] for name, fn in _FORMS.items()}
    modules = {name.rsplit(".", 1)[0] for name in _FORMS}
    for module_name in modules:
        namespace = vars(sys.modules[module_name])
        for key, value in list(namespace.items()):
            if id(value) in by_function:  # the form itself, or a module's imported name of it
                namespace[key] = by_function[id(value)]
    for name in _FORMS:  # every form's own name now refers to its compiled form
        module_name, attr = name.rsplit(".", 1)
        assert getattr(sys.modules[module_name], attr) is _JITTED[name], name
    _compiled = True


KERNELS = ("auto", "numpy", "compiled")
"""How a computation with two kernels runs (the batched simulator's step, the expert's cost): numpy array
operations (the reference), one compiled loop of scalar forms (needs numba), or ``auto``: compiled where
numba is installed and imports, else numpy."""


def resolve(kernel: str, *modules: str) -> str:
    """``numpy`` or ``compiled`` for a kernel name (:data:`KERNELS`); a clear error for an unknown name, or
    (:class:`KernelUnavailable`) for ``compiled`` without numba.  For ``compiled``, ``modules`` (the kernel
    modules whose scalar forms the computation runs) are imported and every form is compiled."""
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {', '.join(KERNELS)}, got {kernel!r}")
    wanted = kernel
    if kernel == "auto":
        kernel = "compiled" if AVAILABLE else "numpy"
    if kernel == "compiled":
        try:
            require()
            for module in modules:
                importlib.import_module(module)  # registers its forms before compiling
            compile_all()
        except KernelUnavailable:
            if wanted != "auto":
                raise
            kernel = "numpy"
    return kernel


def is_compiled() -> bool:
    """Whether :func:`compile_all` has run in this process."""
    return _compiled


__all__ = ["AVAILABLE", "KERNELS", "KernelUnavailable", "compile_all", "is_compiled", "python_form",
           "require",
           "resolve", "scalar"]
