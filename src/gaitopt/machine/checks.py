"""Checks shared by the machine readers: regular input files and physically sane magnitudes.

- :func:`read_regular_file`: the bytes of a regular file; a directory, FIFO,
  socket or device (also through a symbolic link) is refused at once, and so is
  a file larger than :data:`MAX_FILE_BYTES`.
- :func:`check_machine_ranges`: every number of a :class:`~gaitopt.machine.model.Machine`
  within :data:`RANGES`, so that no later computation overflows.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np

from ..errors import ProblemFileError

__all__ = ["read_regular_file", "file_kind", "check_machine_ranges", "RANGES", "MAX_FILE_BYTES"]

#: Largest machine, URDF or problem file read [bytes].
MAX_FILE_BYTES = 64 * 1024 * 1024

#: Largest magnitude of each kind of number of a machine, with its unit.
RANGES = {
    "mass": (1e6, "kg"), "length": (1e3, "m"), "angle": (1e3, "rad"), "inertia": (1e6, "kg m^2"),
    "gravity": (1e3, "m/s^2"), "effort": (1e9, "N m or N"), "velocity": (1e9, "rad/s or m/s"),
}


def file_kind(mode: int) -> str | None:
    """What a non-regular file is ("a directory", "a named pipe (FIFO)", ...), or None for a regular file."""
    for test, text in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return text
    return None if stat.S_ISREG(mode) else "not a regular file"


def read_regular_file(path, error=ProblemFileError, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of the regular file ``path``; never blocks on a FIFO or reads a device.

    Parameters
    ----------
    path : str or Path
    error : type
        The :class:`~gaitopt.errors.GaitoptError` subclass raised.
    limit : int
        Largest size read [bytes].

    Raises
    ------
    GaitoptError
        (``error``) naming the file: missing, a directory, FIFO, socket or device
        (the message says which; through a link it names the target), too large, unreadable.
    """
    path = Path(path)
    if "\0" in str(path):
        raise error("a file name cannot hold a NUL character", file=repr(str(path)))
    try:
        st = os.stat(path)
    except FileNotFoundError:
        what = "broken symbolic link" if os.path.islink(path) else "file not found"
        raise error(what, file=path) from None
    except OSError as e:
        raise error(f"cannot read the file ({e.strerror})", file=path) from None
    kind = file_kind(st.st_mode)
    if kind is not None:
        link = f" (a link to {os.path.realpath(path)})" if os.path.islink(path) else ""
        raise error(f"is {kind}{link}, not a regular file", file=path)
    if st.st_size > limit:
        raise error(f"is too large ({st.st_size} bytes; the limit is {limit})", file=path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise error(f"cannot read the file ({e.strerror})", file=path) from None
    try:
        if file_kind(os.fstat(fd).st_mode) is not None:  # replaced between stat and open
            raise error("is not a regular file", file=path)
        chunks, total = [], 0
        while True:
            b = os.read(fd, 1 << 20)
            if not b:
                break
            chunks.append(b)
            total += len(b)
            if total > limit:
                raise error(f"is too large (more than {limit} bytes)", file=path)
        return b"".join(chunks)
    except OSError as e:
        raise error(f"cannot read the file ({e.strerror})", file=path) from None
    finally:
        os.close(fd)


def _check(value, kind, what, file, key, leg, error, positive=False, allow_inf=False):
    v = np.asarray(value, dtype=float)
    limit, unit = RANGES[kind]
    finite = np.isfinite(v)
    if allow_inf:
        finite = finite | np.isinf(v)
    bad = ~finite | (np.isfinite(v) & (np.abs(v) > limit))
    if positive:
        bad |= v <= 0
    if np.any(bad):
        shown = v.tolist() if v.ndim else float(v)
        raise error(f"{what} = {shown} is out of range (|value| <= {limit:g} {unit}"
                    f"{', > 0' if positive else ''})", file=file, key=key, leg=leg)


def check_machine_ranges(machine, file=None, key=None, error=ProblemFileError) -> None:
    """Refuse a machine with a number beyond :data:`RANGES` or a non-unit axis (after normalising).

    Masses, centres of mass, inertias, joint placements, feet and gravity must be
    finite and within the ranges; effort and velocity limits finite (or none) and
    within theirs; position limits may be infinite.

    Raises
    ------
    GaitoptError
        (``error``) naming the file, the key, the leg and the link or joint.
    """
    _check(machine.gravity, "gravity", "gravity", file, key, None, error)
    links = [(None, machine.body)] + [(leg.name, k) for leg in machine.legs for k in leg.links]
    for leg, link in links:
        w = f"link '{link.name}'"
        _check(link.inertial.mass, "mass", f"{w}: mass", file, key, leg, error)
        _check(link.inertial.com, "length", f"{w}: centre of mass", file, key, leg, error)
        _check(link.inertial.inertia, "inertia", f"{w}: inertia", file, key, leg, error)
    for leg in machine.legs:
        _check(leg.foot, "length", "foot", file, key, leg.name, error)
        for j in leg.joints:
            w = f"joint '{j.name}'"
            axis = np.asarray(j.axis, dtype=float)
            if not (np.all(np.isfinite(axis)) and abs(np.linalg.norm(axis) - 1.0) < 1e-6):
                raise error(f"{w}: axis is not a finite non-zero vector (its components overflow)",
                            file=file, key=key, leg=leg.name)
            _check(j.origin_xyz, "length", f"{w}: origin xyz", file, key, leg.name, error)
            _check(j.origin_rpy, "angle", f"{w}: origin rpy", file, key, leg.name, error)
            for attr in ("effort", "velocity"):
                v = getattr(j, attr)
                if v is not None:
                    _check(v, attr, f"{w}: {attr} limit", file, key, leg.name, error, positive=True,
                           allow_inf=True)
            for attr in ("lower", "upper"):
                v = getattr(j, attr)
                if v is not None and np.isnan(v):
                    raise error(f"{w}: {attr} limit is NaN", file=file, key=key, leg=leg.name)
