"""What the benchmarks ran on: one block of text printed before their figures."""
from __future__ import annotations

import os
import platform
import statistics
import sys
import time


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe() -> str:
    """CPU, cores, load, Python / numpy / Pinocchio versions and the BLAS numpy uses."""
    import numpy as np
    import pinocchio
    from threadpoolctl import threadpool_info

    blas = [f"{i['internal_api']} {i.get('version') or ''} ({i['num_threads']} threads)".replace("  ", " ")
            for i in threadpool_info() if i["user_api"] == "blas"]
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (f"machine: {_cpu_model()}, {os.cpu_count()} logical cores, load average {load} (1/5/15 min)\n"
            f"         {platform.system()} {platform.release()}; Python {platform.python_version()}, "
            f"numpy {np.__version__}, pinocchio {pinocchio.__version__}; BLAS {', '.join(blas) or 'none found'}\n"
            f"         run at {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: {' '.join(sys.argv)}")


def timings(fn, repeat: int):
    """Wall times of ``repeat`` calls of ``fn`` (after one warm-up) and the last result."""
    out = fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return times, out


def rate_range(count: int, times) -> str:
    """'best (median, worst)' of count / time: the best is what an unloaded machine gives."""
    rates = sorted(count / t for t in times)
    return f"{rates[-1]:>10,.0f} ({statistics.median(rates):,.0f}, {rates[0]:,.0f})"
