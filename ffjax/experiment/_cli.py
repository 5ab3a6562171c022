"""The ``ffjax`` command: ``ffjax <command> [arguments]`` (``ffjax <command> --help`` for each).

    ffjax paper-tables [--n 100] [--map real] ...   the paper's success / OPM tables
    ffjax paper-report [--results results/paper]   both tables, every stored planner / predictor side by side
    ffjax sweep --param horizon=3,4,5 ...          a grid over planner parameters
    ffjax ablate [--variants ...] ...              the ablation variants
    ffjax soak [--episodes 1000] [--workers 2]     randomized episodes, each checked (exceptions, NaN plans)
    ffjax maps [--out results/maps]                the maps and reference paths as PNGs
    ffjax demo                                     what ``make demo`` runs: maps, then paper-tables --n 5
    ffjax bench NAME [arguments]                   experiments/bench_NAME.py of the repository checkout

The benchmarks stay scripts of the repository checkout (see ``_commands.run_bench``). The package's
``__init__`` does not import this module, so ``python -m ffjax.experiment._cli`` runs it cleanly.
"""
from __future__ import annotations

import sys

from ._ablate import run_ablations
from ._commands import run_bench, run_demo
from ._maps import show_maps
from ._report import run_paper_report
from ._soak import run_soak
from ._sweep import run_sweep
from ._tables import run_paper_tables

COMMANDS = {"paper-tables": run_paper_tables, "paper-report": run_paper_report, "sweep": run_sweep,
            "ablate": run_ablations, "soak": run_soak, "maps": show_maps,
            "demo": run_demo, "bench": run_bench}


def main(argv=None) -> int:
    """Entry point of the ``ffjax`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"ffjax: unknown command {command!r}; choose one of {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    COMMANDS[command](rest, prog=f"ffjax {command}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
