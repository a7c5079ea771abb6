"""guia_sound."""
