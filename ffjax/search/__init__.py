"""ffjax.search (see DESIGN.md)."""
