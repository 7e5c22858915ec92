"""Lazy re-exports for subpackages whose modules import heavy libraries.

Loading a protocol imports every stage's ``config`` module, and importing
``study.train.config`` runs ``study/train/__init__.py`` first. If that file
imported torch (or pingouin) eagerly, every ``study`` command, even ``study
validate``, would pay seconds for it. A subpackage lists its public names and
the modules that define them; each module is imported on first use (PEP 562).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package`` that import ``exports[name]`` on first access.

    Examples
    --------
    >>> getattr_, dir_ = lazy_exports("study", {"derive_seed": "study.seeds"})
    >>> getattr_("derive_seed")(1, "a") == __import__("study.seeds").seeds.derive_seed(1, "a")
    True
    """

    def __getattr__(name: str) -> Any:
        try:
            module = exports[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        return getattr(import_module(module), name)

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__
