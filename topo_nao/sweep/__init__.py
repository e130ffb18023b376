"""Headless sweeps (``topo-nao batch``): a base scenario and its variations, run in parallel,
summarised.

A sweep file (YAML, safe loader) names a base scenario and what to vary::

    name: sweep-holding        # default: the file's stem
    base: holding              # built-in name, or a path relative to the sweep file
    seed: 0                    # seed of the random draws
    timeout: 120               # per-run wall-clock limit [s] (default 600)
    retries: 2                 # Ray: retries of a task whose worker process died
    overrides: {duration: 3.0, recording: {enabled: false}}   # applied to every run
    grid:                      # cartesian product, first key slowest
      robots.b.x: [0.16, 0.17, 0.18]
      robots.b.yaw: [-0.2, 0.0, 0.2]
    random:                    # `samples` draws, uniform in [low, high]
      samples: 10
      ranges: {robots.b.y: [-0.02, 0.02]}

Field paths address the scenario's YAML mapping: dotted names with list indices
(``robots.b.x``, ``pairs[0].weight``, ``pairs[0].schedule[1].writhe``,
``robots.b.place.distance``). A path must exist in the base file or name a field the
declared schema knows (``recording.enabled``, ``robots.b.joints.HeadYaw``). Overrides may be
nested mappings (merged key by key) or dotted paths; an override ``null`` removes the field
(not given: its default), e.g. ``robots.b.x: null`` before varying ``robots.b.place.*``.
The file's fields are declared in ``topo_nao/scenario/schema/sweep_file.py`` (``SweepFile``;
``topo-nao schema --sweep`` prints its JSON Schema) and ``topo-nao validate`` checks a sweep
file with every run's scenario. With both grid and random, every grid point is combined with every draw;
the draws are made once from ``numpy.random.default_rng(seed)``, sample by sample, ranges
in file order, so the same sweep file and seed give the same parameter sets.

Every run's scenario (base + overrides + its parameters) is validated before anything
runs; the problems of the sweep file and of the built scenarios are reported one line each
(``"<file>: <field path>: <what>"``) as a :class:`~topo_nao.errors.ScenarioError`.

Outputs in the sweep directory ``DIR``:

- ``sweep.json``: the plan (sweep file, seed, every run's index, name and parameters);
- ``runs/<index>-<short params>/``: ``params.json`` (index, parameters, the scenario data),
  the run's own outputs (``scenario.yaml``, ``timeseries.csv``, ``metrics.json``), ``run.log``
  (the worker's output), ``result.json`` (how the run ended, as the sweep saw it);
- ``summary.csv`` (one row per run), ``summary.json`` (success rate, failure counts,
  medians, wall time, runs per core-minute), ``success.png`` (success over the varied parameters).

A run is *done* iff its ``metrics.json`` exists, parses and does not say ``aborted``;
``resume`` skips done runs, and refuses a directory whose ``sweep.json`` differs from the
sweep in anything that changes a run (:data:`PLAN_KEYS`) or is not a plan. Every file is
written atomically (temporary file + rename).

Runs execute in worker processes (``python -m topo_nao.sweep.worker --serve``), one per
core, each running many runs one after another (imports, compiled kernels and models are
loaded once; a run gives the same outputs, bit for bit, as alone in a fresh process). A
crash, a hang (killed at the timeout) or a killed worker still fails only that run: its
worker is replaced for the next. ``summary.json``'s ``runs_per_core_minute`` (runs finished
now, failed ones included, per minute of wall time per worker that ran: ``workers``, at
most one per run to run; ``workers_requested`` is what was asked for) is the sweep's throughput;
the terminal summary prints it. Failure reasons:
``criteria missed``, ``diverged``, ``aborted``, ``crashed`` (signal or exit code),
``timeout``, ``invalid scenario``, ``error`` (an exception in the run). A run that completed
with nothing to decide its outcome is ``not judged`` (``no success criteria``, or ``hold
window too short``: every criterion it could judge passed, the window's could not be);
runs stopped by Ctrl-C are ``interrupted`` and runs never started ``not run`` (none of these
counts in the success rate, which is None when no run was judged; the medians are over the
completed runs with a window long enough to judge).

Test hook: ``TOPO_NAO_BATCH_FAULT="2:crash,3:hang"`` injects a fault into the runs of those
indices: ``crash`` (SIGSEGV), ``kill`` (SIGKILL), ``exit`` (exit code 7), ``error`` (an
exception), ``hang``; with the Ray backend also ``die_once`` / ``die`` (the Ray worker
process exits on the first / every attempt, exercising the task retries).

Modules, imported one way (each only from those above it; no other topo_nao module but
the command line imports this package):

- :mod:`~topo_nao.sweep.schema`: field paths, the sweep file (:class:`Sweep`, :class:`RunSpec`);
- :mod:`~topo_nao.sweep.expansion`: the runs of a sweep, its plan (``sweep.json``) and resume checks;
- :mod:`~topo_nao.sweep.outcomes`: how a run ended (:class:`RunOutcome`), the fault hook;
- :mod:`~topo_nao.sweep.local_backend`: the local process pool, a run's task and the reused worker processes;
- :mod:`~topo_nao.sweep.ray_backend`: the runs as Ray tasks;
- :mod:`~topo_nao.sweep.report`: the typed summary row, ``summary.csv``/``summary.json``, the plot;
- :mod:`~topo_nao.sweep.runner`: :func:`run_sweep` (directory, progress, Ctrl-C, exit code);
- :mod:`~topo_nao.sweep.worker`: the runs in processes of their own (imports no other sweep module).
"""

from __future__ import annotations

from topo_nao.errors import BatchError
from topo_nao.sweep.outcomes import FAULT_ENV, RunOutcome, classify, is_done, parse_faults, read_metrics
from topo_nao.sweep.expansion import expand_sweep, plan_difference, plan_of
from topo_nao.sweep.report import SummaryRow, SweepResult, plot_success, summary_lines
from topo_nao.sweep.runner import run_sweep
from topo_nao.sweep.schema import RunSpec, Sweep, format_field_path, load_sweep, parse_field_path, parse_sweep

__all__ = [
    "BatchError", "FAULT_ENV", "RunOutcome", "RunSpec", "SummaryRow", "Sweep", "SweepResult", "classify",
    "expand_sweep", "format_field_path", "is_done", "load_sweep", "parse_faults", "parse_field_path",
    "parse_sweep", "plan_difference", "plan_of", "plot_success", "read_metrics", "run_sweep", "summary_lines",
]
