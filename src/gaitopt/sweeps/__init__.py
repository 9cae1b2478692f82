"""The sweeps layer: one problem solved over a grid of values, on any ``concurrent.futures`` executor.

- :mod:`~gaitopt.sweeps.spec`: ``--vary`` specifications and grids of points;
- :mod:`~gaitopt.sweeps.engine`: :func:`sweep`, solver reuse, warm starts, dispatch;
- :mod:`~gaitopt.sweeps.folder`: the sweep folder's files, ``summary.csv``, progress;
- :mod:`~gaitopt.sweeps.plots`: the sweep's plots.
"""
import importlib

#: Public name -> submodule that defines it (imported on first use, so that importing the package is light).
_NAMES = {
    "sweep": "engine",
    "SweepResult": "engine",
    "clear_cache": "engine",
    "parse_spec": "spec",
    "parse_vary": "spec",
    "make_points": "spec",
    "rebuild_summary": "folder",
    "plot_sweep": "plots",
    "figures": "plots",
}
__all__ = list(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
