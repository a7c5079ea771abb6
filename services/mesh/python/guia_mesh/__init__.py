"""guia_mesh."""
