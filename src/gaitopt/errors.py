"""gaitopt's exception classes.

Every error a user can cause is a :class:`GaitoptError`. Its message names the
place of the fault: the file, the key, the leg or the instant. The CLI prints
``str(error)`` as one line on stderr and exits non-zero.
"""
from __future__ import annotations

#: Longest run of non-blank characters (a value, a name, a path) a message shows whole [characters].
MAX_WORD = 240
#: Longest message shown whole [characters].
MAX_MESSAGE = 3000


def shorten(text: str, max_word: int = MAX_WORD, max_message: int = MAX_MESSAGE) -> str:
    """``text`` on one line (whitespace collapsed) with every over-long word and an over-long whole cut.

    A word (a run of non-blank characters: a value, a name, a path) longer than ``max_word`` keeps its
    first ``max_word - 40`` and last 20 characters around ``...[N characters]...``, so a 5,000-character
    name echoed by an error still names itself recognisably in one readable line; a message longer than
    ``max_message`` keeps its start and end the same way.
    """
    def cut(word, limit):
        if len(word) <= limit:
            return word
        head, tail = limit - 40, 20
        return f"{word[:head]}...[{len(word)} characters]...{word[-tail:]}"

    text = " ".join(cut(w, max_word) for w in str(text).split())
    if len(text) > max_message:
        head, tail = max_message - 500, 400
        text = f"{text[:head]} ...[{len(text)} characters in all]... {text[-tail:]}"
    return text


class GaitoptError(Exception):
    """Base class of gaitopt's errors.

    Parameters
    ----------
    message : str
        What is wrong.
    file, key, leg, instant : optional
        Where it is wrong; each given one is prefixed to the message.

    The text is one line, over-long values cut (:func:`shorten`); ``reason`` keeps ``message`` as given.
    """

    def __init__(self, message: str, *, file=None, key=None, leg=None, instant=None):
        self.file, self.key, self.leg, self.instant = file, key, leg, instant
        self.reason = message
        where = []
        if file is not None:
            where.append(str(file))
        if key is not None:
            where.append(f"key '{key}'")
        if leg is not None:
            where.append(f"leg '{leg}'")
        if instant is not None:
            where.append(f"t={instant:.6g} s" if isinstance(instant, (int, float)) else f"at {instant}")
        text = (": ".join(where) + ": " + message) if where else message
        super().__init__(shorten(text))


class ModelError(GaitoptError, ValueError):
    """A machine description is invalid (mass, inertia, axis, structure)."""


class ProblemFileError(GaitoptError, ValueError):
    """A TOML problem or machine file is malformed, has an unknown key or misses one."""


class URDFError(GaitoptError, ValueError):
    """A URDF cannot be read as a walking machine with three-joint legs."""


class SingularLegError(GaitoptError, ArithmeticError):
    """A stance leg's basis is singular (d_j = e_j1 . e_j2 x e_j3 ~ 0)."""


class NoSupportBasisError(GaitoptError, ArithmeticError):
    """No three-support basis exists (for example collinear feet)."""


class StanceError(GaitoptError, ValueError):
    """A stance set is invalid: unknown leg names, bad shape, or a method that needs another stance count."""


class MotionConditionError(GaitoptError, ArithmeticError):
    """With fewer than three stance legs the ground cannot produce the required body wrench.

    Two feet cannot produce a moment about the line through them, one foot a moment about itself, and
    in flight nothing: the body motion violates such a motion condition. ``condition`` names it,
    ``value`` is its residual [N or N m], ``tolerance`` the bound it exceeds.
    """

    def __init__(self, message: str, *, condition=None, value=None, tolerance=None, **where):
        super().__init__(message, **where)
        self.condition, self.value, self.tolerance = condition, value, tolerance


class GaitError(GaitoptError, ValueError):
    """A gait program is invalid (unknown pattern, bad duty factor, too few stance legs)."""


class SolveError(GaitoptError, RuntimeError):
    """An optimisation failed or ended infeasible; ``report`` holds the details."""

    def __init__(self, message: str, report=None, **where):
        super().__init__(message, **where)
        self.report = report


class SweepError(GaitoptError, ValueError):
    """A parameter sweep specification is invalid."""
