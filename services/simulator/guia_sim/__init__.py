"""guia_sim."""
