"""ffjax.sampling (see DESIGN.md)."""
