"""The main job (``make demo``): the paper's experiment with a small N, then its tables and figures.

Runs on the real maps when ../shared/scenarios exists, else on the built-in maps; writes
``results/demo/episodes.csv``, the figures and GIFs, and the map overview PNGs.
"""
from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import paper_tables  # noqa: E402
import show_maps  # noqa: E402

if __name__ == "__main__":
    out = HERE.parent / "results" / "demo"
    sys.argv = [sys.argv[0], "--out", str(out / "maps")]
    show_maps.main()
    paper_tables.main(["--n", "5", "--out", str(out), "--figures", "--json", str(out / "summary.json")])
