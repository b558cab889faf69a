"""Overhead of the Python binding: a battery-only CLTC-P `simulate` from Python against the
same Rust call (`hess::api::simulate`, inputs built from the same objects) timed inside the
extension, in the same process. Prints both times and their ratio; exits non-zero if the ratio
exceeds --max-ratio (the goal of issue 15: 1.5).

    python python/bench/simulate_bench.py [--n 300] [--max-ratio 1.5] [--no-trace]
"""

import argparse
import sys
import time

import hess
from hess import _hess


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=50, help="calls per timing")
    ap.add_argument("--repeats", type=int, default=20,
                    help="timings of each side, interleaved (a shared machine's load hits both); "
                         "the best of each is kept")
    ap.add_argument("--max-ratio", type=float, default=1.5)
    ap.add_argument("--no-trace", action="store_true", help="summary only (trace=False)")
    a = ap.parse_args()
    trace = not a.no_trace
    v, c = hess.Vehicle.preset("sedan"), hess.Cycle.builtin("cltc_p")
    hess.simulate(v, c, trace=trace)  # warm up (page faults, first allocations)

    def python_side():
        t0 = time.perf_counter()
        for _ in range(a.n):
            r = hess.simulate(v, c, trace=trace)
        assert r.summary["steps"] == c.steps
        return (time.perf_counter() - t0) / a.n

    rust, py = float("inf"), float("inf")
    for _ in range(a.repeats):
        rust = min(rust, _hess._bench_simulate_rust(v._v, c._c, a.n, trace))
        py = min(py, python_side())
    ratio = py / rust
    print(f"simulate sedan cltc_p battery-only, trace={trace}: Rust {rust * 1e6:.0f} µs, "
          f"Python {py * 1e6:.0f} µs per call, ratio {ratio:.2f} (goal ≤ {a.max_ratio})")
    return 0 if ratio <= a.max_ratio else 1


if __name__ == "__main__":
    sys.exit(main())
