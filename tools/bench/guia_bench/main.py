"""Entry point of `guia-bench` (same as `python -m guia_bench`)."""

from guia_bench.__main__ import main

__all__ = ["main"]
