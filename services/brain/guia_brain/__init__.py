"""guia_brain."""
