"""The runs of a store that did not end ``ok``: how many, why, and how to retry them."""

from __future__ import annotations

import collections
import re
from typing import Any, Mapping, Sequence

#: The reasons shown per status (the most frequent first).
REASONS_SHOWN = 3


def went_wrong_summary(rows: Sequence[Mapping[str, Any]]) -> str:
    """One paragraph on the failed and diverged runs among ``rows`` ('' if none).

    Failed runs raised (their error says where) and ``--retry-failed``
    reruns them; diverged runs finished but went wrong (cost not finite,
    J/Jbar above the scenario's ``divergence_ratio``, states far outside the
    state bounds): they are deterministic, so rerunning the same scenario
    gives the same run, and what helps is a changed scenario (another
    solver, bounds, weights), which is a new variant with its own runs.
    """
    by_status: dict[str, collections.Counter] = {"failed": collections.Counter(),
                                                "diverged": collections.Counter()}
    for row in rows:
        if row["status"] in by_status:
            by_status[row["status"]][_reason(row.get("error"))] += 1
    parts = []
    for status, advice in (
            ("failed", "`--retry-failed` reruns them"),
            ("diverged", "the same scenario diverges the same way; change it (solver, "
                         "state bounds, weights, or divergence_ratio) to rerun them")):
        reasons = by_status[status]
        count = sum(reasons.values())
        if not count:
            continue
        shown = "; ".join(f"{n}x {reason}" for reason, n in reasons.most_common(REASONS_SHOWN))
        more = len(reasons) - REASONS_SHOWN
        others = f"; {more} other reason(s)" if more > 0 else ""
        parts.append(f"{count} run(s) {status} ({shown}{others}): {advice}")
    if not parts:
        return ""
    return ("; ".join(parts) + f" (of {len(rows)} stored; the errors are in the store, "
            "`tlqr-drake export`)")


def _reason(error: Any) -> str:
    """The kind of an error: its text with numbers as ``#``, so similar runs group."""
    text = " ".join(str(error or "no error recorded").split())
    return _NUMBER.sub("#", text)


_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|\binf\b|\bnan\b")
