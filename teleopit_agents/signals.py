"""Stopping training from outside: SIGTERM / SIGINT end it at the next iteration boundary."""

from __future__ import annotations

import signal
import threading


class StopRequest:
    """SIGTERM / SIGINT (Ctrl-C) end training at the next iteration boundary: checkpoint, then exit.

    The first signal only sets ``requested``, so the checkpoint holds a whole iteration (raising inside the
    update left the parameters half-stepped, and TorchRL's loss turned the interrupt into an unrelated
    ``RuntimeError`` on its way out); a second signal stops at once (``KeyboardInterrupt``).
    """

    def __init__(self) -> None:
        self.requested = False
        self._previous: dict = {}

    def handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt(f"signal {signum} (second)")
        self.requested = True
        print(f"\nsignal {signum}: stopping after this iteration (again to stop now)", flush=True)

    def install(self) -> StopRequest:
        """Handle SIGTERM and SIGINT (only from the main thread, where Python allows signal handlers)."""
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._previous[sig] = signal.signal(sig, self.handle)
        return self

    def uninstall(self) -> None:
        """Put back the handlers that were there before (training inside a larger program)."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
