"""Diagram builders: a scenario and an algorithm wired into the closed loop."""
