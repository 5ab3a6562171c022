"""The paper's comparison: both tables for every stored planner / predictor / variant, side by side (Markdown).

Same as ``ffjax paper-report``; see ``ffjax.experiment.run_paper_report`` (``--help`` for the flags).
"""
from ffjax.experiment import run_paper_report as main

if __name__ == "__main__":
    main()
