"""Generated C for CasADi functions, compiled with the system compiler and kept in a disk cache.

The cache lives in ``$GAITOPT_CACHE`` (default: the user's cache folder, e.g. ``~/.cache/gaitopt``). An entry
is a shared object ``<name>-<toolchain>.so`` and its manifest ``.json`` (the function's signature and the
shared object's SHA-256); ``name`` carries the caller's key of what the function computes, ``toolchain`` the
compiler, its version and flags, so an entry is only ever loaded where it was made for. Writes are atomic
(a temporary file renamed into place) and a compilation holds a file lock, so processes sharing the cache (a
sweep's workers, parallel tests) neither clash nor compile the same entry twice. A truncated, corrupt or
foreign entry is removed and rebuilt.

- :func:`load_cached`: the entry's function, or None.
- :func:`compile_cached`: compile now (waiting for another process compiling the same entry), then load.
- :func:`compile_in_background`: write the C source and compile it in a detached process, for the next run.
- :func:`cache_info`, :func:`clear_cache`: for ``gaitopt cache info`` and ``gaitopt cache clear``.
- :func:`compile_function`: compiled C with the signature of any function, cached by its source.

Flags: ``-O1`` by default (``GAITOPT_CFLAGS`` to change): on the NLP's largest units it compiles several
times faster than ``-O2`` for nearly the same speed, and runs 3-4 times faster than ``-O0``.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from functools import lru_cache
from pathlib import Path

import casadi as ca

from ..errors import GaitoptError

__all__ = ["cache_dir", "compiler_available", "toolchain", "load_cached", "compile_cached", "compile_in_background",
           "cache_info", "clear_cache", "compile_function", "CFLAGS"]

#: Compiler flags of the cached units (``GAITOPT_CFLAGS`` overrides the optimisation level and extras).
CFLAGS = ("-O1",)
_ALWAYS = ("-fPIC", "-shared")
#: Flags of :func:`compile_function` (small functions evaluated in large batches: worth the full optimiser).
POINTWISE_FLAGS = ("-O3", "-march=native")


def cache_dir() -> Path:
    """The cache folder (created on first use): ``$GAITOPT_CACHE``, else the user's cache folder for gaitopt."""
    env = os.environ.get("GAITOPT_CACHE")
    if env:
        d = Path(env)
    else:
        import platformdirs

        d = Path(platformdirs.user_cache_dir("gaitopt", appauthor=False))
    d.mkdir(parents=True, exist_ok=True)
    return d


def _flags() -> tuple:
    extra = os.environ.get("GAITOPT_CFLAGS")
    return tuple(extra.split()) if extra else CFLAGS


def _compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "cc"))


def compiler_available() -> bool:
    """Whether a C compiler is on the PATH (``$CC``, default ``cc``)."""
    return _compiler() is not None


@lru_cache(maxsize=8)
def _toolchain(cc: str, flags: tuple) -> str:
    try:
        version = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        version = ""
    text = "\n".join([os.path.realpath(cc), version.splitlines()[0] if version else "", " ".join(flags + _ALWAYS),
                      ca.__version__, sys.platform])  # type: ignore[attr-defined]  # not in casadi's stubs
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def toolchain(flags: tuple | None = None) -> str:
    """A short hash of the compiler (path and version), the flags, CasADi's version and the platform."""
    cc = _compiler()
    if cc is None:
        raise GaitoptError(f"no C compiler '{os.environ.get('CC', 'cc')}' on the PATH")
    return _toolchain(cc, _flags() if flags is None else tuple(flags))


def _paths(name: str, flags: tuple | None = None) -> tuple:
    stem = cache_dir() / f"{name}-{toolchain(flags)}"
    return stem.with_suffix(".so"), stem.with_suffix(".json"), stem.with_suffix(".lock")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _signature(f: ca.Function) -> dict:
    return {"name": f.name(), "n_in": f.n_in(), "n_out": f.n_out(),
            "nnz_in": [f.nnz_in(i) for i in range(f.n_in())], "nnz_out": [f.nnz_out(i) for i in range(f.n_out())]}


def _remove(*paths) -> None:
    for p in paths:
        try:
            os.remove(p)
        except FileNotFoundError:
            pass


def load_cached(name: str, flags: tuple | None = None) -> tuple:
    """``(function, notice)``: the cached compiled function ``name`` (None if absent), and a one-line notice if an
    entry was found broken (truncated, corrupt, foreign) and removed ("" otherwise)."""
    so, manifest, _ = _paths(name, flags)
    if not so.exists() or not manifest.exists():
        return None, ""
    try:
        info = json.loads(manifest.read_text())
        if info.get("sha256") != _sha256(so) or info.get("signature", {}).get("name") != name:
            raise ValueError("its checksum or name does not match its manifest")
        f = ca.external(name, str(so))
        if _signature(f) != info["signature"]:
            raise ValueError("its signature does not match its manifest")
        return f, ""
    except (OSError, ValueError, KeyError, RuntimeError, json.JSONDecodeError) as e:
        _remove(so, manifest)
        return None, f"cache entry {so.name} was unusable ({str(e).splitlines()[0][:120]}); rebuilt"


def _generate(f: ca.Function, directory: Path) -> Path:
    """Write the C source of ``f`` into ``directory``; its path."""
    name = f.name()
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    cg.add(f)
    return Path(cg.generate(str(directory) + os.sep))


def _compile_source(src: Path, name: str, signature: dict, flags: tuple | None = None) -> None:
    """Compile ``src`` into the cache entry ``name`` under its lock (nothing if another process made it)."""
    from filelock import FileLock

    flags = _flags() if flags is None else tuple(flags)
    so, manifest, lock = _paths(name, flags)
    with FileLock(str(lock)):
        if so.exists() and manifest.exists():
            return
        cc = _compiler()
        if cc is None:
            raise GaitoptError("no C compiler on the PATH")
        fd, tmp = tempfile.mkstemp(dir=so.parent, prefix=f".{so.stem}-", suffix=".so")
        os.close(fd)
        try:
            res = subprocess.run([cc, *flags, *_ALWAYS, str(src), "-o", tmp, "-lm"], capture_output=True, text=True)
            if res.returncode != 0:
                tail = (res.stderr.strip().splitlines() or ["(no output)"])[-1]
                raise GaitoptError(f"compiling {name} failed: {tail}")
            digest = _sha256(Path(tmp))
            os.replace(tmp, so)
        finally:
            _remove(tmp)
        mtmp = manifest.with_name(f".{manifest.name}.{os.getpid()}")
        mtmp.write_text(json.dumps({"signature": signature, "sha256": digest, "made": time.time()}))
        os.replace(mtmp, manifest)


def compile_cached(f: ca.Function, name: str | None = None, flags: tuple | None = None) -> ca.Function:
    """Compile ``f`` into the cache entry ``name`` (default ``f.name()``, which must equal it) and load it."""
    name = name or f.name()
    if f.name() != name:
        raise ValueError(f"the function is named {f.name()!r}, not {name!r}")
    loaded, _ = load_cached(name, flags)
    if loaded is not None:
        return loaded
    with tempfile.TemporaryDirectory() as tmp:
        src = _generate(f, Path(tmp))
        _compile_source(src, name, _signature(f), flags)
    loaded, notice = load_cached(name, flags)
    if loaded is None:
        raise GaitoptError(f"the compiled {name} could not be loaded: {notice}")
    return loaded


def _jobs() -> Path:
    d = cache_dir() / "pending"
    d.mkdir(exist_ok=True)
    return d


def compile_in_background(f: ca.Function, name: str | None = None) -> bool:
    """Queue ``f`` for compilation into the cache by a detached, low-priority worker process (for the next run).

    One worker at a time compiles the queued functions, the smallest first, so a first run leaves at most one
    core busy. False if ``f`` is cached or queued already."""
    name = name or f.name()
    so, manifest, _ = _paths(name)
    job = _jobs() / name
    if (so.exists() and manifest.exists()) or job.exists():
        return False
    tmp = Path(tempfile.mkdtemp(dir=_jobs(), prefix=".new-"))
    _generate(f, tmp)
    (tmp / "signature.json").write_text(json.dumps(_signature(f)))
    try:
        os.rename(tmp, job)  # the job appears complete or not at all
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
        return False
    _spawn_worker()
    return True


def _spawn_worker() -> None:
    """Start a detached worker (it exits at once if another one is running)."""
    cmd = [sys.executable, "-m", "gaitopt.mechanics.codegen", "worker"]
    env = {**os.environ, "GAITOPT_CACHE": str(cache_dir())}
    # through a shell that exits at once: the worker is nobody's child, and leaves no zombie behind
    sh = subprocess.Popen(["/bin/sh", "-c", 'nice -n 10 "$@" >/dev/null 2>&1 </dev/null &', "sh", *cmd], env=env,
                          start_new_session=True)
    sh.wait()


def _work() -> int:
    """Compile the queued jobs, the smallest first, while holding the queue's lock; the number compiled."""
    from filelock import FileLock, Timeout

    done = 0
    while True:
        try:
            with FileLock(str(cache_dir() / "queue.lock"), timeout=0):
                while True:
                    jobs = sorted((p for p in _jobs().iterdir() if p.is_dir() and not p.name.startswith(".")),
                                  key=lambda p: sum(f.stat().st_size for f in p.glob("*.c")))
                    if not jobs:
                        break
                    job = jobs[0]
                    try:
                        src = next(job.glob("*.c"))
                        _compile_source(src, job.name, json.loads((job / "signature.json").read_text()))
                        done += 1
                    except (StopIteration, OSError, ValueError, GaitoptError):
                        pass  # a broken job is dropped; the next run queues it again
                    finally:
                        shutil.rmtree(job, ignore_errors=True)
        except Timeout:
            return done  # another worker holds the queue
        if not any(p.is_dir() and not p.name.startswith(".") for p in _jobs().iterdir()):
            return done


def cache_info() -> dict:
    """``{"folder", "entries", "bytes", "pending"}`` of the cache: compiled entries, their size on disk, and the
    compilations under way."""
    d = cache_dir()
    sos = [p for p in d.glob("*.so") if not p.name.startswith(".")]
    pending = [p for p in _jobs().iterdir() if p.is_dir() and not p.name.startswith(".")]
    return {"folder": str(d), "entries": len(sos), "bytes": int(sum(p.stat().st_size for p in sos)),
            "pending": len(pending)}


def clear_cache() -> int:
    """Remove every entry of the cache; the number of entries removed."""
    d = cache_dir()
    n = 0
    for p in list(d.iterdir()):
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
            continue
        if p.suffix == ".so" and not p.name.startswith("."):
            n += 1
        _remove(p)
    return n


def compile_function(f: ca.Function, compiler: str | None = None) -> ca.Function:
    """Compiled C with the signature of ``f``, cached by the hash of its generated source."""
    if compiler is not None:
        os.environ["CC"] = compiler
    if not compiler_available():
        raise GaitoptError(f"C compiler '{os.environ.get('CC', 'cc')}' not found; use backend='vm'")
    with tempfile.TemporaryDirectory() as tmp:
        src = _generate(f, Path(tmp)).read_bytes()
    key = hashlib.sha256(src).hexdigest()[:20]
    return _compile_renamed(f, f"{f.name()}_{key}")


def _compile_renamed(f: ca.Function, name: str) -> ca.Function:
    """``f`` compiled under the cache entry ``name`` (its inputs and outputs named as ``f``'s)."""
    loaded, _ = load_cached(name, POINTWISE_FLAGS)
    if loaded is not None:
        return loaded
    sym = ca.SX if f.is_a("SXFunction") else ca.MX
    ins: list = [sym.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    return compile_cached(ca.Function(name, ins, f.call(ins), f.name_in(), f.name_out()), name,
                          POINTWISE_FLAGS)


def main(argv=None) -> int:
    """``python -m gaitopt.mechanics.codegen worker``: the background worker of :func:`compile_in_background`."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] != ["worker"]:
        print("usage: python -m gaitopt.mechanics.codegen worker", file=sys.stderr)
        return 2
    _work()
    return 0


if __name__ == "__main__":
    sys.exit(main())
