"""Read a machine from a file of any supported kind (:func:`load_machine`)."""
from __future__ import annotations

from pathlib import Path

import os

from ..errors import ProblemFileError
from .checks import file_kind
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
        Missing file, a directory, FIFO, socket or device instead of a regular file (refused at once,
        saying which), unknown extension, malformed or invalid TOML.
    URDFError
        An invalid URDF.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".urdf", ".toml"):
        raise ProblemFileError(f"unknown machine file type '{path.suffix}' (expected .urdf or .toml)", file=path)
    _check_regular(path, ProblemFileError)
    if suffix == ".urdf":
        return load_urdf(path, **kw)
    if kw:
        raise TypeError(f"load_machine: options {sorted(kw)} apply to URDF files only")
    return load_machine_toml(path)


def _check_regular(path: Path, error) -> None:
    """Refuse at once a path that is missing or not a regular file, saying what it is."""
    if "\0" in str(path):
        raise error("a file name cannot hold a NUL character", file=repr(str(path)))
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise error("broken symbolic link" if os.path.islink(path) else "file not found", file=path) from None
    except OSError as e:
        raise error(f"cannot read the file ({e.strerror})", file=path) from None
    kind = file_kind(mode)
    if kind is not None:
        link = f" (a link to {os.path.realpath(path)})" if os.path.islink(path) else ""
        raise error(f"is {kind}{link}, not a regular file", file=path)
