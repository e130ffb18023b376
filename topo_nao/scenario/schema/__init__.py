"""The schema of scenario and sweep files, declared once: every section with each field's
type, default, unit, range and a one-line description (docs/scenarios.md).

Validation (``scenario/reader.py``), the defaults, the field reference of
docs/scenarios.md and the JSON Schema (``topo-nao schema``, ``scenario/reference.py``)
follow from these declarations; the checks that need the robot models (names of joints,
bodies, paths, keyframes; joint ranges; overlaps) are in ``robot_config``, ``pair_config``,
``motion``, ``comparison`` and the simulation. Sections read as given are the values a run
uses (:class:`~topo_nao.scenario.schema.robots.RobotConfig`, ...);
``scenario/assembled.py`` assembles them into a Scenario.

Modules, each importing only those before it: ``fields`` (the building blocks: the base of
every section, :func:`~topo_nao.scenario.schema.fields.F`, the plain field types),
``bounds`` (the bounds every number, list and name is checked against, and the field types
made from them), ``robots`` and ``pairs`` (those sections), ``scenario_file`` (the other
sections and the scenario file) and ``sweep_file`` (the sweep file). Their public names are
importable from ``topo_nao.scenario``.
"""
