"""What the benchmark scripts share: the median wall time of a call, compiled and warm
(scripts run as `python benchmarks/NAME.py`, so they import this as `timing`)."""

from __future__ import annotations

import statistics
import time


def median_seconds(call, repeats: int) -> float:
    """The median of `repeats` timed calls of `call()`, after one untimed call (numba compiles
    or loads its cache on the first)."""
    call()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)
