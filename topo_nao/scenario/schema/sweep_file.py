"""The schema of a sweep file (``topo-nao batch``), declared once as the scenario file's
is (``scenario_file.py``): a base scenario and what to vary, by a grid and by random
draws. Its validation against the base scenario is ``topo_nao/sweep/schema.py``'s.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import AfterValidator, Field

from topo_nao.scenario.schema.bounds import MAX_RUNS, MAX_SEED, FieldPath, RunName
from topo_nao.scenario.schema.fields import Declared, Expect, F, Integer, NamedEntries, Number, Text, band


class RandomDraws(Declared):
    """``random``: draws uniform in [low, high], ``samples`` of them, from
    ``numpy.random.default_rng(seed)``, sample by sample, ranges in file order."""

    samples: Integer = F(doc="number of draws", ge=1, le=MAX_RUNS)
    ranges: Annotated[dict[FieldPath, Annotated[tuple[Number, Number], AfterValidator(band(None))]],
                      NamedEntries] = F(doc="field path → [low, high]", min_length=1)

    partial = True


class SweepFile(Declared):
    """A sweep file (``topo-nao batch``): a base scenario and what to vary."""

    name: RunName | None = F(None, "names the sweep directory (default: the file's name, made plain; letters of "
                             "any script kept)")
    description: Text = F("", "what the sweep shows")
    base: Text = F(doc="the base scenario: a built-in name, or a path relative to the sweep file")
    seed: Integer = F(0, "seed of the random draws", ge=0, le=MAX_SEED)
    timeout: Number = F(600.0, "each run's wall-clock limit", unit="s", gt=0.0, le=7 * 86400.0)
    retries: Integer = F(2, "Ray: retries of a run whose worker process died", ge=0, le=10)
    overrides: Annotated[dict[FieldPath, Any], Expect("a mapping field path → value")] = F(
        {}, "field path (or nested mapping of them) → value, applied to every run in "
                                   "file order; null: the field is not given")
    grid: Annotated[dict[FieldPath, Annotated[list[Any], Expect("a non-empty list of values"),
                                         Field(min_length=1, max_length=MAX_RUNS)]], NamedEntries] = F(
        {}, "field path → values: the cartesian product, first key slowest")
    random: RandomDraws | None = F(None, "random draws, each combined with every grid point")
