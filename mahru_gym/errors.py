"""Exceptions of mahru_gym: every error it raises on purpose derives from `MahruGymError`."""

from __future__ import annotations


class MahruGymError(Exception):
    """Base class of all mahru_gym errors."""


class ConfigError(MahruGymError, ValueError):
    """A configuration value is unknown, of the wrong type or out of its allowed range."""


class FootstepError(MahruGymError, ValueError):
    """An explicit footstep is infeasible (outside the step limits, or the feet would overlap)."""


class PlanningError(MahruGymError, ValueError):
    """The pattern generator cannot plan the requested walk (e.g. too few footsteps)."""


class ModelError(MahruGymError):
    """The robot model is inconsistent (missing joint, frame, sensor, ...)."""


class SessionError(MahruGymError, RuntimeError):
    """A walking session or env was used wrongly (stepped after its episode ended, before
    `reset`, or with arguments of the wrong shape)."""


class OutputError(MahruGymError, ValueError):
    """An output cannot be written: bad path or extension, unwritable folder, or too large."""


class ObservationError(MahruGymError, ValueError):
    """An observation given to a policy's `predict` has the wrong shape, type or values."""


def mujoco_gl_message(exc: BaseException) -> str | None:
    """The one-line error for MuJoCo's import refusing the `MUJOCO_GL` variable (a user's
    setting, bad input for a command), or None for any other exception."""
    if "MUJOCO_GL" not in str(exc):
        return None
    return f"error: {' '.join(str(exc).split())}; allowed e.g. egl (headless), osmesa, glfw"


def exit_on_bad_mujoco_gl() -> None:
    """For a command's `__main__`, before anything imports MuJoCo: import it, and where its
    import refuses `MUJOCO_GL` (`mujoco_gl_message`), print the one-line error and exit 2
    instead of a traceback from deep inside the imports."""
    import sys

    try:
        import mujoco  # noqa: F401
    except RuntimeError as exc:
        message = mujoco_gl_message(exc)
        if message is None:
            raise
        print(message, file=sys.stderr)
        sys.exit(2)
