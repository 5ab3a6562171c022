"""ffjax.collision (see DESIGN.md)."""
