"""ffjax.sim (see DESIGN.md)."""
