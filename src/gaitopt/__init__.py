"""gaitopt: gait programs and the optimal distribution of driving forces of walking machines.

Implements Telegin & Fedorov (2014), "Optimal distribution of driving forces and
moments of walking apparatus with three-part limbs", symbolically in CasADi.
"""
from .errors import (GaitoptError, ModelError, ProblemFileError, URDFError, SingularLegError,
                     NoSupportBasisError, StanceError, GaitError, SolveError, SweepError)
from .model import Inertial, Joint, Leg, Link, Machine
from .state import State

__all__ = ["GaitoptError", "ModelError", "ProblemFileError", "URDFError", "SingularLegError",
           "NoSupportBasisError", "StanceError", "GaitError", "SolveError", "SweepError", "Inertial", "Joint",
           "Leg", "Link", "Machine", "State", "load_machine", "distribute", "distribute_batch", "load_problem",
           "solve", "load_result", "sweep"]

__version__ = "0.1.0"


def __getattr__(name):  # lazy imports keep `import gaitopt` light
    if name in ("load_machine",):
        from .io import load_machine
        return load_machine
    if name in ("distribute", "distribute_batch", "Distribution"):
        from . import api
        return getattr(api, name)
    if name in ("load_problem",):
        from .problem import load_problem
        return load_problem
    if name in ("solve",):
        from .solver import solve
        return solve
    if name in ("load_result",):
        from .result import load_result
        return load_result
    if name in ("sweep",):
        from .sweep import sweep
        return sweep
    raise AttributeError(f"module 'gaitopt' has no attribute {name!r}")
