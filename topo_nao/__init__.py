"""topo-nao: two Nao humanoids in MuJoCo controlled in topology coordinates.

Reproduces Ho, Komura, Ramamoorthy, Vijayakumar, "Controlling Humanoid Robots in Topology
Coordinates", IROS 2010.
"""

__version__ = "0.1.0"
