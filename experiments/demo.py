"""The main job (``make demo``): the paper's experiment with a small N, then its tables and figures.

Runs on the real maps when ../shared/scenarios exists, else on the built-in maps; writes
``results/demo/episodes.csv``, the figures and GIFs, and the map overview PNGs. Same as ``ffjax demo``.
"""
from ffjax.experiment import run_demo as main

if __name__ == "__main__":
    main()
