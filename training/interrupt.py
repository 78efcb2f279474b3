"""Ctrl-C during training, deferred to a safe point.

SIGINT raises `KeyboardInterrupt` wherever the main thread happens to be. In a training loop
that is sometimes inside a file write: SB3's `EvalCallback` saving `best/best_model.zip`, a
checkpoint's `model.zip`. torch's zip writer then fails in its own cleanup
(`RuntimeError: ... unexpected pos`), the `KeyboardInterrupt` is lost behind that error, and
the run ends with a traceback and a half-written file instead of the resume hint (this happened
in CI). `DeferredInterrupt` records the first SIGINT instead; the trainer's callback ends
`model.learn` at the next env step, and the trainer writes a checkpoint there and stops. A second
SIGINT interrupts at once, as an impatient user expects; if that one lands inside a write, the
error it leaves is still reported as an interrupt (`caused_by_interrupt`).
"""

from __future__ import annotations

import signal
import threading


class DeferredInterrupt:
    """A context in which the first SIGINT only sets `requested`; the handler in force before
    it is restored on exit, and by the first SIGINT (so that a second one acts as it would).
    It changes nothing, and `requested` stays False, outside the main thread (where Python does
    not let a handler be set), where SIGINT is ignored (a run started in the background by a
    non-interactive shell stays deaf to it) and where the handler is not Python's."""

    def __init__(self) -> None:
        self.requested = False
        self._old = None

    def __enter__(self) -> DeferredInterrupt:
        if threading.current_thread() is not threading.main_thread():
            return self
        old = signal.getsignal(signal.SIGINT)
        if old not in (None, signal.SIG_IGN):
            self._old = old  # before the handler is in: a SIGINT at once finds it
            signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        self.requested = True
        signal.signal(signal.SIGINT, self._old)

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None


def caused_by_interrupt(exc: BaseException) -> bool:
    """Whether `exc` is a `KeyboardInterrupt` or was raised while one was being handled (its
    `__context__` / `__cause__` chain holds one): torch's zip writer, interrupted, raises a
    `RuntimeError` from its cleanup that hides the interrupt."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False
