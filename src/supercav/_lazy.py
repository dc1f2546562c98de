"""Public names of a package imported on first use (PEP 562 module ``__getattr__``), so that importing the
package, or a light module inside it, does not import scipy: the command line starts in a fraction of a second.
"""

from __future__ import annotations

import importlib


def lazy_names(package: str, names: dict, namespace: dict):
    """``(__getattr__, __dir__)`` for ``package``: ``names`` maps each public name to the module defining it;
    a name is imported at its first use and then kept in ``namespace`` (the package's globals)."""

    def __getattr__(name):
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(names))

    return __getattr__, __dir__
