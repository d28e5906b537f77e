"""The tlqr-drake command line."""

try:
    from tlqr_drake.cli.main import main
except KeyboardInterrupt:   # Ctrl-C while numpy and the command line still import
    import sys

    def main(argv: list[str] | None = None) -> int:
        """What the console script runs after an interrupted import: one line, 130."""
        print("tlqr-drake: interrupted", file=sys.stderr)
        return 130

__all__ = ["main"]
