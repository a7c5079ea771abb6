"""guia_map_editor."""
