"""Progress of a sweep on standard error: points done, failed, remaining, ETA."""

from __future__ import annotations

import sys
import time


class Progress:
    """A one-line progress report, rewritten at every finished point."""

    def __init__(self, total: int, skipped: int, enabled: bool) -> None:
        self.total, self.skipped, self.enabled = total, skipped, enabled
        self.done = self.failed = 0
        self.t0 = time.perf_counter()

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += failed
        if not self.enabled:
            return
        todo = self.total - self.skipped
        remaining = todo - self.done
        rate = (time.perf_counter() - self.t0) / self.done
        eta = time.strftime("%H:%M:%S", time.gmtime(rate * remaining))
        sys.stderr.write(
            f"\r  points: {self.done}/{todo} done ({self.failed} failed), "
            f"{remaining} remaining, ETA {eta}   "
        )
        if remaining == 0:
            sys.stderr.write("\n")
        sys.stderr.flush()
