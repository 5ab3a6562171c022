"""ffjax.predict (see DESIGN.md)."""
