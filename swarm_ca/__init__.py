"""swarm_ca: aggregate collision-cone collision avoidance for small-UAS swarms (Smith 2009)."""

__version__ = "0.1.0"
