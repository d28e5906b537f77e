"""``ScenarioError``, in a module of its own so that the scenario's sections
(``core/triggers.py``) raise it without importing the scenario module."""


class ScenarioError(ValueError):
    """A scenario field is missing, malformed or out of range."""
