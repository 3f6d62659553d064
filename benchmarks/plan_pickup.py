"""plan_pickup timings: library median/spread, states explored, time against grid resolution.

Run: python benchmarks/plan_pickup.py  (the service round trip adds DDS latency on top; see
docs/planner.md).
"""
import math
import statistics
import time

from palm_planner.configuration import Task
from palm_planner.planner import REFERENCE_START, plan_pickup
from palm_planner.search import SearchLimits


def timed(limits: SearchLimits) -> tuple[float, int, bool]:
    t = time.perf_counter()
    plan = plan_pickup(Task(), REFERENCE_START, limits=limits)
    return time.perf_counter() - t, plan.explored, plan.success


def main() -> None:
    times = [timed(SearchLimits())[0] for _ in range(10)]
    print(f"reference plan: median {statistics.median(times):.3f} s, min {min(times):.3f}, max {max(times):.3f} (10 runs)")
    print("resolution (mm, deg)   time (s)   explored   success")
    for d_mm, deg in ((10, 4), (5, 2), (2.5, 1), (1.25, 0.5)):
        limits = SearchLimits((d_mm / 1000, math.radians(deg), math.radians(deg)), max_states=5000)
        dt, explored, ok = timed(limits)
        print(f"{d_mm:8.2f} {deg:6.2f} {dt:12.3f} {explored:9d}   {ok}")


if __name__ == "__main__":
    main()
