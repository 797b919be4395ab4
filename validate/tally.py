"""A campaign's summary, accumulated draw by draw in memory that does not grow with the draws.

Draws are counted as they finish (passed, diverged, per criterion passed and largest value);
the median and 95th percentile of each criterion's value are exact: from the values kept in
memory while there are at most ``KEPT`` of them, else selected in passes over the campaign's
own ``draws.jsonl`` (a histogram narrows to the bin holding the rank, which is then sorted).
"""

from __future__ import annotations

import json
from array import array
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np

from validate.metrics import wilson

KEPT = 1 << 20  # chosen: 8 MB of values per criterion before quantiles are read from disk
BINS = 4096  # chosen: a pass narrows the range to one bin in 4096
BATCH = 1 << 16


class Done:
    """The indices of finished draws: every index below ``prefix`` and the set ``extra``
    (draws finish nearly in order, so ``extra`` stays about as large as the pool)."""

    def __init__(self, indices: Iterable[int] = ()):
        self.prefix, self.extra = 0, set()
        for i in indices:
            self.add(i)

    def add(self, i: int) -> None:
        if i >= self.prefix:
            self.extra.add(i)
        while self.prefix in self.extra:
            self.extra.discard(self.prefix)
            self.prefix += 1

    def __contains__(self, i: int) -> bool:
        return i < self.prefix or i in self.extra

    def __len__(self) -> int:
        return self.prefix + len(self.extra)


class Tally:
    """The campaign summary of ``validate_run``: rates with Wilson 95% intervals and the
    spread of each criterion's value; the draw with index 0 kept whole (the report shows it)."""

    def __init__(self):
        self.draws = self.passed = self.diverged = 0
        self.first = None
        self.criteria: dict[str, dict] = {}
        self.values: dict[str, array | None] = {}

    def add(self, r) -> None:
        self.draws += 1
        self.passed += bool(r.passed)
        self.diverged += r.status == "diverged"
        if r.index == 0:
            self.first = r
        for name, c in r.criteria.items():
            acc = self.criteria.setdefault(name, {"passed": 0, "max": None, "finite": 0})
            acc["passed"] += bool(c["passed"])
            v = c["value"]
            if v is not None and np.isfinite(v):
                acc["finite"] += 1
                acc["max"] = v if acc["max"] is None else max(acc["max"], v)
                kept = self.values.setdefault(name, array("d"))
                if kept is not None:
                    kept.append(v)
                    if len(kept) > KEPT:
                        self.values[name] = None  # read back from the log at the end

    def summary(self, log: Path | None = None) -> dict:
        """The summary (``log``: the campaign's draws, one JSON line each, read when a
        criterion had more finite values than fit in memory)."""
        n = self.draws
        out = {"draws": n, "passed": self.passed, "pass_rate": self.passed / n,
               "pass_rate_ci95": wilson(self.passed, n), "diverged": self.diverged,
               "diverged_rate_ci95": wilson(self.diverged, n), "criteria": {}}
        for name, acc in self.criteria.items():
            median = p95 = None
            if acc["finite"]:
                kept = self.values.get(name)
                if kept is not None:
                    median, p95 = np.quantile(np.frombuffer(kept), [0.5, 0.95])
                else:
                    median, p95 = quantiles(lambda name=name: _criterion_values(log, name),
                                            [0.5, 0.95])
                median, p95 = float(median), float(p95)
            out["criteria"][name] = {
                "passed": acc["passed"], "pass_rate_ci95": wilson(acc["passed"], n),
                "median": median, "p95": p95,
                "max": None if acc["max"] is None else float(acc["max"])}
        return out


def _criterion_values(log: Path, name: str) -> Iterator[float]:
    with log.open() as f:
        for line in f:
            v = json.loads(line)["criteria"][name]["value"]
            if v is not None and np.isfinite(v):
                yield float(v)


def quantiles(values: Callable[[], Iterable[float]], qs) -> list[float]:
    """``np.quantile``'s (linear) quantiles of the numbers ``values()`` yields, computed in
    passes over them with at most ``KEPT`` of them in memory."""
    n, lo, hi = 0, np.inf, -np.inf
    for batch in _batches(values()):
        n += len(batch)
        lo, hi = min(lo, batch.min()), max(hi, batch.max())
    out = []
    for q in qs:
        h = (n - 1) * q
        a = _kth(values, int(np.floor(h)), lo, hi)
        b = _kth(values, int(np.ceil(h)), lo, hi)
        out.append(a + (h - np.floor(h)) * (b - a))
    return out


def _kth(values, k: int, lo: float, hi: float) -> float:
    """The k-th smallest (from 0) of the values, the smallest of which is ``lo`` and the
    largest ``hi``."""
    below = 0  # values < lo
    while lo < hi:
        edges = np.unique(np.linspace(lo, hi, BINS + 1))
        counts = np.zeros(len(edges) - 1, dtype=np.int64)
        for batch in _batches(values()):
            counts += np.histogram(batch[(batch >= lo) & (batch <= hi)], bins=edges)[0]
        cum = below + np.cumsum(counts)
        b = int(np.searchsorted(cum, k + 1))
        start = int(cum[b] - counts[b])
        last = b == len(counts) - 1  # np.histogram's last bin holds its right edge too

        def in_bin(batch, b=b, last=last, edges=edges):
            return batch[(batch >= edges[b]) & ((batch <= edges[b + 1]) if last else
                                                (batch < edges[b + 1]))]

        if counts[b] <= KEPT:
            kept = np.sort(np.concatenate([in_bin(x) for x in _batches(values())]))
            return float(kept[k - start])
        if len(counts) == 1:  # lo and hi are neighbouring doubles: nothing lies between
            at_lo = sum(int(np.sum(x == lo)) for x in _batches(values()))
            return float(lo if k - below < at_lo else hi)
        inside = [(x.min(), x.max()) for x in map(in_bin, _batches(values())) if len(x)]
        below, lo, hi = start, min(a for a, _ in inside), max(b for _, b in inside)
    return float(lo)


def _batches(values: Iterable[float]) -> Iterator[np.ndarray]:
    buf = array("d")
    for v in values:
        buf.append(v)
        if len(buf) == BATCH:
            yield np.frombuffer(buf, dtype=float).copy()
            buf = array("d")
    if buf:
        yield np.frombuffer(buf, dtype=float).copy()
