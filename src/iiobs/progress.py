"""The one progress line of every long command: ``label  37% (detail)`` on stderr, redrawn in
place on a terminal and silent elsewhere (a log file, a pipe, a test)."""

from __future__ import annotations

import sys
import time


class Progress:
    """Progress of ``total`` units of work under ``label``; :meth:`update` with the units done
    and an optional detail, :meth:`done` at the end. ``enabled = False`` (or stderr not a
    terminal) prints nothing; ``always`` prints even off a terminal, one line per update."""

    def __init__(
        self, label: str, total: float, enabled: bool = True, always: bool = False
    ) -> None:
        self.label, self.total = label, max(float(total), 1e-300)
        self.tty = sys.stderr.isatty()
        self.enabled = enabled and (self.tty or always)
        self.start = time.perf_counter()
        self._last = -1

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def update(self, done: float, detail: str = "") -> None:
        if not self.enabled:
            return
        pct = int(100 * done / self.total)
        if pct == self._last and self.tty:
            return
        self._last = pct
        text = f"{self.label} {pct:3d}%" + (f" ({detail})" if detail else "")
        if self.tty:
            print(f"\r{text}".ljust(60), end="", file=sys.stderr, flush=True)
        else:
            print(text, file=sys.stderr, flush=True)

    def note(self, text: str) -> None:
        """A free-form state (``label: text``) in place of a percentage."""
        if self.enabled:
            line = f"{self.label}: {text}"
            print(
                (f"\r{line}".ljust(72)) if self.tty else line,
                end="" if self.tty else "\n",
                file=sys.stderr,
                flush=True,
            )

    def done(self, detail: str = "") -> None:
        if not self.enabled:
            return
        text = f"{self.label} done in {self.elapsed:.1f} s" + (f" ({detail})" if detail else "")
        print(("\r" if self.tty else "") + text.ljust(60), file=sys.stderr, flush=True)
