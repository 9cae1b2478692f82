"""Generated and compiled C for CasADi functions, cached on disk by the hash of the source.

``compile_function(f)`` returns a ``casadi.Function`` with the same signature
that runs compiled C. The shared object is cached in ``$GAITOPT_CACHE`` (default
``~/.cache/gaitopt``) and written atomically, so concurrent processes can share
it. A missing C compiler raises :class:`gaitopt.errors.GaitoptError`.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from ..errors import GaitoptError

CFLAGS = ("-O3", "-march=native", "-fPIC", "-shared")


def cache_dir() -> Path:
    d = Path(os.environ.get("GAITOPT_CACHE", Path.home() / ".cache" / "gaitopt"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def compile_function(f: ca.Function, compiler: str | None = None) -> ca.Function:
    """Generate C for ``f``, compile it once into a shared object and load it with ``casadi.external``."""
    cc = compiler or os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise GaitoptError(f"C compiler '{cc}' not found; use backend='vm'")
    with tempfile.TemporaryDirectory() as tmp:
        name = f.name()
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(f)
        src_path = Path(cg.generate(tmp + os.sep))
        src = src_path.read_bytes()
        key = hashlib.sha256(src + " ".join(CFLAGS).encode() + cc.encode()).hexdigest()[:20]
        so = cache_dir() / f"{name}_{key}.so"
        if not so.exists():
            tmp_so = Path(tmp) / "out.so"
            res = subprocess.run([cc, *CFLAGS, str(src_path), "-o", str(tmp_so), "-lm"],
                                 capture_output=True, text=True)
            if res.returncode != 0:
                raise GaitoptError(f"compiling {name} failed: {res.stderr.strip().splitlines()[-1:]}")
            fd, part = tempfile.mkstemp(dir=so.parent, suffix=".part")
            os.close(fd)
            shutil.copyfile(tmp_so, part)
            os.replace(part, so)
    return ca.external(name, str(so))
