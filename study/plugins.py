"""A user's code made visible to the command line and to Dask workers.

A plugin is an importable module that registers what it adds when imported (today: solvers,
with :func:`solvers.register_solver`). The command line imports every module named by
``--plugin MODULE`` and every entry point of the group :data:`ENTRY_POINT_GROUP` of the
installed distributions; a campaign hands the same list to its workers, which import it before
their first run, so a registered solver works on a cluster as it does in one process.

Examples
--------
In a package's ``pyproject.toml``::

    [project.entry-points."auv_governor_study.plugins"]
    my_solver = "my_package.governor_solver"
"""

from __future__ import annotations

import importlib
import importlib.metadata
import sys
from collections.abc import Iterable

from study.errors import StudyError

__all__ = ["ENTRY_POINT_GROUP", "PluginError", "load_plugins"]

ENTRY_POINT_GROUP = "auv_governor_study.plugins"


class PluginError(StudyError):
    """A plugin module that cannot be imported (the message names it)."""


def load_plugins(modules: Iterable[str] = (), entry_points: bool = True) -> list[str]:
    """Import the named modules and the installed entry points; returns what was loaded.

    Raises
    ------
    PluginError
        If a module cannot be imported or raises while it registers.
    """
    loaded = []
    names = list(modules)
    if entry_points:
        names += [ep.value for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)]
    for name in dict.fromkeys(names):
        module = name.split(":", 1)[0]
        if "" not in sys.path and module not in sys.modules:
            sys.path.insert(0, "")  # a module beside the caller, as `python -m` finds it
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise PluginError(f"plugin {module!r} cannot be imported ({exc})") from None
        except Exception as exc:  # noqa: BLE001 - a plugin's own failure, named
            raise PluginError(
                f"plugin {module!r} failed while loading: {type(exc).__name__}: {exc}"
            ) from None
        loaded.append(module)
    return loaded
