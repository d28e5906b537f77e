"""Markdown tables from DataFrames (GitHub pipe tables).

Written here rather than with ``DataFrame.to_markdown`` so that no extra
dependency (tabulate) is needed and the tables stay compact: cells are not
padded, so a row reads the same in the file and in a diff.
"""

from __future__ import annotations

import pandas as pd


def to_markdown(frame: pd.DataFrame) -> str:
    """One header row, one separator row and one row per frame row; cells as str."""
    def line(cells) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    lines = [line(frame.columns), "|" + "---|" * len(frame.columns)]
    lines += [line(row) for row in frame.itertuples(index=False, name=None)]
    return "\n".join(lines) + "\n"
