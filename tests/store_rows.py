"""Variants for hand-made stores: a run row needs its variant recorded in the store."""

import hashlib


def setting_variant(store, scenario_hash, *, threshold=0.02, control_horizon=7,
                    rule="spliced", scope="team", axes=None):
    """Record a car variant with this trigger and H_c in ``store``; returns its hash.

    The text is the minimal scenario text those fields read back from (the
    store reads a variant's settings from its text, not from a validated
    scenario). ``axes``: the axis values to record (default: none).
    """
    text = (f"robot: car\ncontrol_horizon: {control_horizon}\ntrigger:\n  rule: {rule}\n"
            f"  threshold: {threshold}\n  scope: {scope}\n")
    digest = hashlib.sha256(text.encode()).hexdigest()
    store.add_variants(scenario_hash, [(digest, text, axes or {})])
    return digest
