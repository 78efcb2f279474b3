"""Ctrl-C (and SIGTERM) during training, deferred to a safe point.

SIGINT raises `KeyboardInterrupt` wherever the main thread happens to be. In a training loop
that is sometimes inside a file write: SB3's `EvalCallback` saving `best/best_model.zip`, a
checkpoint's `model.zip`. torch's zip writer then fails in its own cleanup
(`RuntimeError: ... unexpected pos`), the `KeyboardInterrupt` is lost behind that error, and
the run ends with a traceback and a half-written file instead of the resume hint (this happened
in CI). `DeferredInterrupt` records the first SIGINT or SIGTERM instead (SIGTERM: what a job
runner or `kill` sends before it kills); the trainer's callback ends `model.learn` at the next
env step, and the trainer writes a checkpoint there and stops (`Interrupted`, exit 128 + the
signal's number). A second signal of the same kind acts at once, as an impatient user expects;
a Ctrl-C that lands inside a write is still reported as an interrupt (`interrupt_signal`).
"""

from __future__ import annotations

import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """The run stopped on signal `signum`, its checkpoint written."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


class DeferredInterrupt:
    """A context in which the first of `signals` only sets `signum` (`requested`); the handlers
    in force before are restored on exit, and each by its signal's first arrival (so that a
    second one acts as it would). A signal's handling is left alone outside the main thread
    (where Python does not let a handler be set), where it is ignored (a run started in the
    background by a non-interactive shell stays deaf to SIGINT) and where its handler is not
    Python's."""

    def __init__(self, signals: tuple[int, ...] = STOP_SIGNALS) -> None:
        self.signals = tuple(signals)
        self.signum: int | None = None
        self._old: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def __enter__(self) -> DeferredInterrupt:
        if threading.current_thread() is not threading.main_thread():
            return self
        for s in self.signals:
            old = signal.getsignal(s)
            if old not in (None, signal.SIG_IGN):
                self._old[s] = old  # before the handler is in: a signal at once finds it
                signal.signal(s, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.signum is None:
            self.signum = int(signum)
        signal.signal(signum, self._old[signum])

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old = {}


def interrupt_signal(exc: BaseException) -> int | None:
    """The signal behind `exc`: an `Interrupted`'s, SIGINT for a `KeyboardInterrupt` or for an
    error raised while one was being handled (its `__context__` / `__cause__` chain holds one:
    torch's zip writer, interrupted, raises a `RuntimeError` from its cleanup that hides the
    interrupt); None for any other error."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return getattr(exc, "signum", int(signal.SIGINT))
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None
