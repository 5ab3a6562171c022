"""Closed-loop benchmark on CommonRoad scenario files (issue 19): one resumable row per planning problem, a
table per dataset family, the failures with their reasons, the wall time and the load average.

    python experiments/benchmark.py --scenarios ../shared/scenarios --planner ffstreams --predictor cv --limit 10 \
        [--problem ID] [--json results/benchmark/summary.json]

See ``ffjax.experiment.run_benchmark`` (``--help`` for the flags).
"""
import sys

from ffjax.experiment import run_benchmark

if __name__ == "__main__":
    sys.exit(run_benchmark())
