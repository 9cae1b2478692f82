"""Read a machine from a file of any supported kind (:func:`load_machine`)."""
from __future__ import annotations

from pathlib import Path

from ..errors import ProblemFileError
from .toml_io import load_machine_toml
from .urdf import load_urdf

__all__ = ["load_machine"]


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
