"""guia_bench."""
