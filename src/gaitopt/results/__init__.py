"""The results layer: the result of a solve, its files, plots and animation.

- :mod:`~gaitopt.results.result`: :class:`Result`, :func:`load_result`;
- :mod:`~gaitopt.results.files`: the column layout and the atomic writing of a result folder;
- :mod:`~gaitopt.results.figures`: the headline figures of a plan at every instant (:class:`Figures`,
  :func:`~gaitopt.results.figures.figures`, :meth:`Result.figures`);
- :mod:`~gaitopt.results.plots`: Figures of a result (no ``plt.show()``);
- :mod:`~gaitopt.results.animation`: the stick-figure GIF.
"""
import importlib

#: Public name -> submodule that defines it (imported on first use, so that importing the package is light).
_NAMES = {
    "Result": "result",
    "load_result": "result",
    "save_all": "plots",
    "Figures": "figures",
    "stick_figure_gif": "animation",
}
__all__ = list(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
