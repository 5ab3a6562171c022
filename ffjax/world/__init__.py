"""ffjax.world (see DESIGN.md)."""
