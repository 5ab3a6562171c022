"""ffjax.baselines (see DESIGN.md)."""
