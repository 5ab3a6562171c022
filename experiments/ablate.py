"""Ablations of FFStreams++ on the same seeded episodes: predictor, search, levels, stream set.

Same as ``ffjax ablate``; see ``ffjax.experiment.run_ablations`` (``--help`` for the flags and variants).
"""
from ffjax.experiment import run_ablations as main

if __name__ == "__main__":
    main()
