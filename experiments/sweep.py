"""Parameter sweeps: a grid over planner / prediction parameters, each point on the same seeded episodes.

Same as ``ffjax sweep``; see ``ffjax.experiment.run_sweep`` (``--help`` for the flags).
"""
from ffjax.experiment import run_sweep as main

if __name__ == "__main__":
    main()
