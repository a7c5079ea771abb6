"""guia_testing."""
