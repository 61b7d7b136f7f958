"""Stopping a run without losing work: a SIGTERM (a scheduler's pre-emption, ``kill``) or SIGINT
(Ctrl-C) during training is noted, the step under way finishes, the loop writes ``last.pt`` at
that step, and then the signal takes its usual course (the process ends, or KeyboardInterrupt).
The same signal a second time acts at once (a user who will not wait for a long validation); another
kind after the first (the SIGTERM a process pool sends its workers after their Ctrl-C) waits too."""
from __future__ import annotations

import signal
import threading

SIGNALS = (signal.SIGTERM, signal.SIGINT)


class StopRequest:
    """Context manager: while inside, ``signal`` holds the first SIGTERM / SIGINT received (else None)."""

    def __init__(self):
        self.signal: int | None = None
        self._previous: dict = {}

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():  # only the main thread may set handlers
            self._previous = {sig: signal.signal(sig, self._note) for sig in SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    def _note(self, signum: int, frame) -> None:
        again, self.signal = self.signal == signum, self.signal or signum
        if again:
            self.deliver()

    def deliver(self) -> None:
        """Put the handlers of before back and raise the noted signal with them (SIGTERM on a DDP
        rank that only heard of it from rank 0); where they let the process go on, KeyboardInterrupt."""
        self.__exit__()
        signal.raise_signal(self.signal or signal.SIGTERM)
        raise KeyboardInterrupt
