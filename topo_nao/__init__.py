"""topo-nao: two Nao humanoids in MuJoCo controlled in topology coordinates.

Reproduces Ho, Komura, Ramamoorthy, Vijayakumar, "Controlling Humanoid Robots in Topology
Coordinates", IROS 2010.
"""

__version__ = "0.1.0"

from topo_nao.solver_build import prefer_generic_build as _prefer_generic_build

_prefer_generic_build()  # before mink imports ProxSuite: reproducible runs (solver_build.py)
