"""Closed-loop benchmark on CommonRoad scenario files (issue 19): one resumable row per file, a table per
dataset family, the failures with their reasons.

    python experiments/benchmark.py --scenarios ../shared/scenarios --planner ffstreams --predictor cv --limit 10

See ``ffjax.experiment.run_benchmark`` (``--help`` for the flags).
"""
import sys

from ffjax.experiment import run_benchmark

if __name__ == "__main__":
    sys.exit(run_benchmark())
