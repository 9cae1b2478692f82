"""The optimize layer: problem files, the one NLP assembler, IPOPT and its reports.

- :mod:`~gaitopt.optimize.problem`: :class:`Problem` from TOML, ``--set`` overrides;
- :mod:`~gaitopt.optimize.assemble`: the multiple-shooting NLP, assembled from blocks (:mod:`~gaitopt.optimize.blocks`)
  whose units (:mod:`~gaitopt.optimize.units`) are compiled and cached; IPOPT's callbacks
  (:mod:`~gaitopt.optimize.evaluator`); the row records (:mod:`~gaitopt.optimize.rows`);
- :mod:`~gaitopt.optimize.freedom`: footholds and phase durations as decision variables;
- :mod:`~gaitopt.optimize.solver`: :class:`Solver`, :func:`solve`, :func:`analyze`, failure reports.
"""
import importlib

#: Public name -> submodule that defines it (imported on first use, so that importing the package is light).
_NAMES = {
    "Problem": "problem",
    "load_problem": "problem",
    "problem_from_dict": "problem",
    "apply_overrides": "problem",
    "Solver": "solver",
    "Solution": "solver",
    "solve": "solver",
    "analyze": "solver",
}
__all__ = list(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
