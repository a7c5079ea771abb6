"""guia_scenario."""
