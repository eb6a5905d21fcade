"""Timing shared by the benchmark scripts."""
import time

import numpy as np


def median_seconds(func, repeats: int) -> float:
    """Median wall-clock seconds of ``repeats`` calls of ``func()``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return float(np.median(times))
