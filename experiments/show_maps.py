"""The built-in maps (and the paper's real maps when ../shared exists) with the set-ups' reference paths:
a summary table and one PNG per map.

Same as ``ffjax maps``; see ``ffjax.experiment.show_maps`` (``--help`` for the flags).
"""
from ffjax.experiment import show_maps as main

if __name__ == "__main__":
    main()
