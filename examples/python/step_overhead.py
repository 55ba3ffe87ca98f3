"""Overhead of one `CompassGait.step` call from Python over the Rust call.

    python examples/python/step_overhead.py [calls]

Times `w.step(x, u)` from Python (numpy float64 inputs, result attributes
not read) and the Rust `Walker::step` alone in a loop inside the same
extension (`stepwise._native.time_rust_step`), from the passive fixed point
(a whole swing) and from a state that falls at once (the cheapest step, so
the overhead is most visible); prints the mean per call and the difference.
Best of 5 rounds each.
"""

import sys
import time

import numpy as np

import stepwise
from stepwise import _native


def per_call(f, n):
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(n):
            f()
        best = min(best, (time.perf_counter() - t) / n)
    return best


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    w = stepwise.CompassGait(fast=True)
    u = np.zeros(6)
    for name, x in [("fixed point", w.passive_gait().section), ("fall", np.array([0.3, -3.0, 0.0]))]:
        py = per_call(lambda: w.step(x, u), n)
        rust = min(_native.time_rust_step(w, x, u, n) for _ in range(5))
        print(f"{name:12s} python {py * 1e6:9.2f} us  rust {rust * 1e6:9.2f} us  overhead {(py - rust) * 1e6:6.2f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
