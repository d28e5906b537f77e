"""The tlqr-drake command line."""

from tlqr_drake.cli.main import main

__all__ = ["main"]
