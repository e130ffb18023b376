"""One exception hierarchy for topo-nao; messages name the bad value and the valid ones."""

from __future__ import annotations


class TopoNaoError(Exception):
    """Base class of every error topo-nao raises on purpose."""


class ScenarioError(TopoNaoError):
    """A scenario or sweep file is invalid.

    Attributes:
        problems: one line per problem, each ``"<file>: <field path>: <what is wrong>"``.
    """

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class ModelError(TopoNaoError):
    """A model, robot, site or path name does not exist."""


class ControllerError(TopoNaoError):
    """The controller was configured inconsistently (not a failed solve: those fall back)."""


class InputError(ScenarioError):
    """A run directory or trajectory file that cannot be read (same one-line problems)."""
