"""The commands of the ``ffjax`` console script beyond the experiment functions: the demo and the benchmarks.

The benchmarks time low-level parts (sampling, collision, search, one cycle, the baseline, prediction,
peer planners) and stay scripts of the repository: they are not installed with the package, so
``ffjax bench`` runs them from the checkout ffjax is imported from (an editable install) and says so
when there is none.
"""
from __future__ import annotations

import runpy
import sys
from pathlib import Path

from ._maps import show_maps
from ._rows import checkout_root, default_results_dir
from ._tables import run_paper_tables


def run_demo(argv=None, *, prog: str | None = None) -> dict:
    """The demo (``make demo``): the map overview, then the paper's experiment with N=5 per scenario, its
    tables and figures, into ``results/demo`` (no arguments)."""
    if argv:
        raise SystemExit(f"{prog or 'demo'} takes no arguments, got {argv}")
    out = default_results_dir() / "demo"
    show_maps(["--out", str(out / "maps")])
    return run_paper_tables(["--n", "5", "--out", str(out), "--figures", "--json", str(out / "summary.json")])


def benchmarks() -> dict[str, Path]:
    """name -> script of the checkout's ``experiments/bench_<name>.py`` (empty without a checkout)."""
    root = checkout_root()
    if root is None:
        return {}
    return {p.stem.removeprefix("bench_"): p for p in sorted((root / "experiments").glob("bench_*.py"))}


def run_bench(argv=None, *, prog: str | None = None) -> None:
    """``bench NAME [arguments]``: run the checkout's ``experiments/bench_NAME.py`` with ``arguments``."""
    argv = list(argv or [])
    found = benchmarks()
    if not found:
        raise SystemExit("ffjax bench: the benchmarks are scripts of the repository checkout (experiments/"
                         "bench_*.py), which this installation does not have; clone the repository and "
                         "`pip install -e .` there")
    if not argv or argv[0] in ("-h", "--help"):
        print(f"usage: {prog or 'ffjax bench'} NAME [arguments]   (NAME --help for its arguments)\n"
              f"benchmarks: {', '.join(found)}")
        return
    name, rest = argv[0], argv[1:]
    if name not in found:
        raise SystemExit(f"ffjax bench: unknown benchmark {name!r}; choose one of {', '.join(found)}")
    saved = sys.argv
    sys.argv = [str(found[name]), *rest]
    try:
        runpy.run_path(str(found[name]), run_name="__main__")
    finally:
        sys.argv = saved
