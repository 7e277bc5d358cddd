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
    """Wall and CPU (process) times of ``repeat`` calls of ``fn`` (after one warm-up), and
    the last result. On a shared machine the CPU time is what the work costs; the wall
    time adds the waits for a core."""
    out = fn()
    times = []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        times.append((time.perf_counter() - t, time.process_time() - c))
    return times, out


def rates(count: int, times) -> dict:
    """Solves per second from :func:`timings`: wall best / median / worst and CPU best."""
    wall = sorted(count / w for w, _ in times)
    return {"best": wall[-1], "median": statistics.median(wall), "worst": wall[0],
            "cpu": max(count / max(c, 1e-9) for _, c in times)}


def rate_cells(r: dict) -> str:
    return f"{r['best']:>10,.0f} {r['median']:>10,.0f} {r['worst']:>10,.0f} {r['cpu']:>10,.0f}"
