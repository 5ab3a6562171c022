"""The soak test: randomized episodes (default 1000, seeds from 1000, every set-up on both maps, CV
prediction) through the local executor, each checked for exceptions, non-finite plans and NaN rows.

Same as ``ffjax soak``; see ``ffjax.experiment.run_soak`` (``--help`` for the flags).
"""
from ffjax.experiment import run_soak as main

if __name__ == "__main__":
    main()
