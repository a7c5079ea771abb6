"""guia_console."""
