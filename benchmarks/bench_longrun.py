"""Long runs (issue 14 item 5): memory bounded by what is kept, not by the duration.

1. A 1-hour travel (500 m at 0.14 m/s, about 3574 s) of the magnetic car, as a user runs
   it: ``magguide simulate travel --speed 0.14 --height 500 --output-rate 500 --json`` in a
   fresh process; its peak resident memory (the kernel's output rows at 500 Hz take
   1.40 GB of it) and its wall time. 500 Hz is the lowest output rate a travel accepts
   (its comfort metrics filter with W_d).
2. A run whose outputs would not fit (``comfort --speed 0.01 --height 500``, 5e4 s): the
   one-line refusal and how long it took to come.

Nothing is asserted against a threshold; the machine's load average is printed.

Usage::

    python benchmarks/bench_longrun.py [--skip-hour]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

HOUR = ["simulate", "travel", "--speed", "0.14", "--height", "500", "--output-rate", "500"]
REFUSED = ["comfort", "--speed", "0.01", "--height", "500"]


def _magguide() -> list[str]:
    exe = Path(sys.executable).with_name("magguide")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "magguide.cli"]


def hour_travel() -> None:
    """Peak memory and time of the 1-hour travel in a child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    out = subprocess.run([*_magguide(), *HOUR, "--json"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # kB, largest child
    if out.returncode != 0:
        print(f"1-hour travel failed (exit {out.returncode}): {out.stderr.strip()}")
        return
    data = json.loads(out.stdout)
    sim = data["comfort"]["simulated_time"]
    note = "" if peak > before else " (an earlier child was larger)"
    print(
        f"1-hour travel ({sim:.0f} s simulated, outputs at 500 Hz): peak memory "
        f"{peak / 1e6:.2f} GB{note}, {wall:.1f} s wall ({sim / wall:.0f}x real time, "
        f"whole command); completed {data['completed']}, min gap {data['min_gap'] * 1e3:.3f} mm"
    )


def refused() -> None:
    """The up-front refusal of a run whose outputs would not fit."""
    t0 = time.perf_counter()
    out = subprocess.run([*_magguide(), *REFUSED], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    line = out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "(nothing)"
    print(f"comfort --speed 0.01 --height 500: exit {out.returncode} after {wall:.1f} s: {line}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-hour", action="store_true", help="only the refusal")
    args = ap.parse_args(argv)
    print("== long runs ==")
    print("load average before: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    refused()
    if not args.skip_hour:
        hour_travel()
    print("load average after: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
