"""Progress of a sweep on stderr: a tqdm bar on a terminal, plain periodic lines otherwise
(a CI log or a file would fill with bar redraws)."""

from __future__ import annotations

import sys
import time

from coordmotion.planner.sweep.point import PointResult

#: Seconds between two plain progress lines.
PLAIN_PERIOD_S = 10.0


class Progress:
    def __init__(self, total: int, done: list[PointResult], stream=None, enabled: bool = True):
        self.stream = stream if stream is not None else sys.stderr
        self.total = total
        self.counts = {"go": 0, "no-go": 0, "error": 0}
        for r in done:
            self.counts[r.verdict] += 1
        self.already = len(done)
        self.finished = len(done)
        self.started = time.monotonic()
        self.next_line = self.started + PLAIN_PERIOD_S
        self.enabled = enabled
        self.bar = None
        if enabled and _is_terminal(self.stream):
            try:
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=total, initial=self.finished, file=self.stream, unit="point",
                                dynamic_ncols=True, smoothing=0.1)
                self.bar.set_postfix_str(self._counts())
        if enabled and self.already:
            self._line(f"resuming: {self.already} of {total} points already done")

    def add(self, row: PointResult) -> None:
        self.counts[row.verdict] += 1
        self.finished += 1
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.set_postfix_str(self._counts(), refresh=False)
            self.bar.update(1)
        elif time.monotonic() >= self.next_line or self.finished == self.total:
            self.next_line = time.monotonic() + PLAIN_PERIOD_S
            self._line(f"sweep: {self.finished}/{self.total} points, {self._counts()}, {self._eta()}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def _counts(self) -> str:
        return f"go {self.counts['go']}, no-go {self.counts['no-go']}, error {self.counts['error']}"

    def _eta(self) -> str:
        ran = self.finished - self.already
        left = self.total - self.finished
        if ran == 0 or left == 0:
            return "done" if left == 0 else "time left unknown"
        per_point = (time.monotonic() - self.started) / ran
        return f"about {per_point * left:.0f} s left"

    def _line(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)


def _is_terminal(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False
