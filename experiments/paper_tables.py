"""The paper's experiments: N randomized episodes per scenario type, success rates and OPM comfort.

Same as ``ffjax paper-tables``; see ``ffjax.experiment.run_paper_tables`` (``--help`` for the flags).
"""
from ffjax.experiment import run_paper_tables as main

if __name__ == "__main__":
    main()
