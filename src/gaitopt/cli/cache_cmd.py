"""The ``cache`` command: the disk cache of compiled NLP units (``gaitopt cache info``, ``gaitopt cache clear``)."""
from __future__ import annotations

from .core import command


@command("cache")
def _add_cache(subparsers):
    p = subparsers.add_parser(
        "cache", help="show or clear the cache of compiled NLP units",
        description="gaitopt compiles the units of every NLP it builds (each evaluation point's derivatives, per "
                    "stance set) with the system C compiler and keeps them in a disk cache, so that the next "
                    "solve of the same structure starts at once. 'info' prints where the cache is, how many "
                    "compiled functions it holds, their size and the compilations queued; 'clear' removes "
                    "them all (they are rebuilt when needed). The cache folder is $GAITOPT_CACHE, else the "
                    "user's cache folder; GAITOPT_COMPILE=background (default), wait or off says what a "
                    "solve does with a unit not in the cache.")
    p.add_argument("action", choices=("info", "clear"), help="info or clear")
    p.set_defaults(run=_run_cache)
    return p


def _run_cache(args) -> int:
    from ..mechanics import codegen
    from ..optimize.units import compile_policy

    if args.action == "clear":
        before = codegen.cache_info()
        n = codegen.clear_cache()
        print(f"removed {n} compiled functions ({before['bytes'] / 1e6:.1f} MB) from {before['folder']}")
        return 0
    info = codegen.cache_info()
    compiler = "yes" if codegen.compiler_available() else "none (the units run interpreted)"
    print(f"folder: {info['folder']}\ncompiled functions: {info['entries']} ({info['bytes'] / 1e6:.1f} MB)\n"
          f"queued for compilation: {info['pending']}\nC compiler: {compiler}\npolicy: {compile_policy()}")
    return 0
