"""Root conftest: the fixtures come from the `guia_testing` plugin (pyproject addopts)."""
