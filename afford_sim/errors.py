"""The one error hierarchy of afford_sim.

Every message says what was expected, what arrived and how to fix it. Causes are chained with
``raise ... from err``. Outcomes (an unstable pose, a low score) are values, never exceptions; these
classes are for breakage and bad input only.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "AffordSimError",
    "ConfigError",
    "DependencyNotInstalled",
    "FileFormatError",
    "FrameError",
    "InputFileError",
    "ShapeError",
    "SimulationError",
    "UnitFailedError",
]


class AffordSimError(Exception):
    """Base class of every error raised on purpose by afford_sim."""


class ShapeError(AffordSimError, ValueError):
    """An array has the wrong shape, dtype or non-finite values.

    Parameters
    ----------
    message : str
        Full message: what was expected, what came, and the remedy.
    name : str
        Name of the offending argument.
    expected : tuple of (int or None)
        Expected shape; ``None`` marks a free dimension.
    actual : tuple of int
        Shape that arrived.
    """

    def __init__(
        self,
        message: str,
        *,
        name: str = "",
        expected: Sequence[int | None] = (),
        actual: Sequence[int] = (),
    ) -> None:
        super().__init__(message)
        self.name = name
        self.expected = tuple(expected)
        self.actual = tuple(actual)


class FrameError(AffordSimError, ValueError):
    """A transform is not a rigid motion, or frames do not chain."""


class ConfigError(AffordSimError, ValueError):
    """A configuration value or option is invalid (names the field and the allowed values)."""


class DependencyNotInstalled(AffordSimError, ImportError):
    """An optional dependency is missing; the message gives the ``pip install`` line."""


class SimulationError(AffordSimError, RuntimeError):
    """A physics simulation diverged, produced NaNs or raised a MuJoCo warning."""


class InputFileError(AffordSimError, OSError):
    """A file cannot be used: missing, unknown extension, or empty of usable data.

    Parameters
    ----------
    message : str
        Full message naming the file and the remedy.
    path : str
        The offending file.
    """

    def __init__(self, message: str, *, path: str = "") -> None:
        super().__init__(message)
        self.path = path


class FileFormatError(InputFileError):
    """A file's header or body is corrupt, truncated or lacks required fields."""


class UnitFailedError(AffordSimError, RuntimeError):
    """A batch unit could not be run: its worker died on every attempt (:mod:`afford_sim.jobs`).

    Parameters
    ----------
    message : str
        Full message naming the unit and the remedy.
    label : str
        Label of the unit.
    key : str
        Content key of the unit.
    attempts : int
        How many times it was started.
    """

    def __init__(self, message: str, *, label: str = "", key: str = "", attempts: int = 0):
        super().__init__(message)
        self.label = label
        self.key = key
        self.attempts = attempts
