"""auv-launch's signals: SIGINT, SIGTERM and SIGHUP end a run as Ctrl-C does, in every runtime, in the foreground
and in the background of a script (docs/design.md §12, "Exit codes").

A shell starts a background job of a non-interactive script with SIGINT ignored, and Python then installs no
handler of its own: the launcher used to run such a job to its end whatever it was sent. SIGTERM (``kill``,
``timeout``) ended the launcher at once and left its nodes flying the mission. Here the three are handled
explicitly, before any node starts (so that the nodes, whose handlers the exec resets, are not started with
SIGINT ignored either): the first one stops the run -- every node is stopped, the recorder finishes the bag,
one line says which signal came at what simulation time -- and the exit code is 128 + the signal's number, as a
shell reports a process killed by it (130 SIGINT, 143 SIGTERM, 129 SIGHUP). A further signal while the run is
stopping is noted and changes nothing: the stop is bounded (the recorder's drain, the nodes' timeouts).
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def exit_code(signum: int) -> int:
    """The exit code of a run ended by signal ``signum``: 128 + its number, as a shell gives it."""
    return 128 + signum


class Interrupted(KeyboardInterrupt):
    """A stop signal, raised in the main thread where it was running."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


class Interrupts:
    """The handlers of :data:`STOP_SIGNALS` for one run of the launcher.

    By default the first signal raises :class:`Interrupted` where the main thread is (waiting for the graph,
    spinning the monitor, warming up the direct runtime's kernels). Inside :meth:`deferred` it only calls the
    hook the block gave (the direct loop stops at its next message, so that a bag is never cut inside a record).
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._raising = True
        self._hook: Callable[[int], None] | None = None
        self._previous: dict[int, object] = {}

    def install(self) -> Interrupts:
        for signum in STOP_SIGNALS:
            self._previous[signum] = signal.signal(signum, self._on_signal)
        return self

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def stopping(self) -> None:
        """From now on a signal is only noted: the run is being stopped already."""
        self._raising, self._hook = False, None

    def _on_signal(self, signum: int, _frame: object) -> None:
        if self.signum is not None:
            return  # stopping already
        self.signum = signum
        if self._hook is not None:
            self._hook(signum)
        elif self._raising:
            raise Interrupted(signum)

    @contextmanager
    def deferred(self, hook: Callable[[int], None]) -> Iterator[None]:
        """Within the block a signal calls ``hook(signum)`` instead of raising; one that came before it is
        handed to the hook at once."""
        self._hook = hook
        if self.signum is not None:
            hook(self.signum)
        try:
            yield
        finally:
            self._hook = None
