"""Machine input and output: URDF files and the ``[machine]`` table of TOML files.

- :func:`load_machine`: read a machine from a ``.urdf`` or ``.toml`` file.
- :mod:`gaitopt.io.urdf`: :func:`load_urdf`, :func:`machine_to_urdf`.
- :mod:`gaitopt.io.toml_machine`: :func:`machine_from_table`,
  :func:`machine_to_table`, :func:`dump_machine_toml`.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import ProblemFileError
from .toml_machine import dump_machine_toml, load_machine_toml, machine_from_table, machine_to_table
from .urdf import load_urdf, load_urdf_string, machine_to_urdf

__all__ = ["load_machine", "load_urdf", "load_urdf_string", "machine_to_urdf", "machine_from_table",
           "machine_to_table", "dump_machine_toml", "load_machine_toml"]


def load_machine(path, **kw):
    """Read a machine from a file, by extension.

    Parameters
    ----------
    path : str or Path
        A ``.urdf`` file (read by :func:`load_urdf`), or a ``.toml`` machine or
        problem file whose ``[machine]`` table describes the machine (read by
        :func:`machine_from_table`).
    **kw
        For ``.urdf`` only: ``feet`` and ``base`` of :func:`load_urdf`.

    Returns
    -------
    Machine

    Raises
    ------
    ProblemFileError
        Missing file, unknown extension, malformed or invalid TOML.
    URDFError
        An invalid URDF.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".urdf", ".toml"):
        raise ProblemFileError(f"unknown machine file type '{path.suffix}' (expected .urdf or .toml)", file=path)
    if not path.is_file():
        raise ProblemFileError("file not found", file=path)
    if suffix == ".urdf":
        return load_urdf(path, **kw)
    if kw:
        raise TypeError(f"load_machine: options {sorted(kw)} apply to URDF files only")
    return load_machine_toml(path)
