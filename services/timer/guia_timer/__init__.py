"""guia_timer."""
