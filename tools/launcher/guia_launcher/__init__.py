"""guia_launcher."""
