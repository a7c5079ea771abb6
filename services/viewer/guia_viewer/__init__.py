"""guia_viewer."""
