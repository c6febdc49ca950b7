"""Names of a package loaded on first use (PEP 562), so that ``slgcm-export`` and ``slgcm-eval`` never import
Lightning: importing it took 6-19 s of every command's start on the 2-core hosts, three times torch's."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["attach"]


def attach(package: str, where: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose public names live in its submodules.

    Parameters
    ----------
    package : str
        The package's ``__name__`` (for the error message).
    where : mapping of str to str
        Public name to the module that defines it, e.g. ``{"read_manifest": "slgcm.data.manifest"}``. Name the
        defining module, not a package that re-exports it: a submodule of the same name as the object
        (``slgcm.training.train``) imported first would otherwise be what the package gives.

    Returns
    -------
    (getattr, dir) : tuple of callables
        Assign them to the package's ``__getattr__`` and ``__dir__``.
    """

    def __getattr__(name: str) -> Any:
        try:
            module = where[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module), name)
        # cached on the package, after the import: importing a submodule binds its name there (slgcm.training.train,
        # the module, would otherwise shadow slgcm.training.train, the function)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(where)

    return __getattr__, __dir__
