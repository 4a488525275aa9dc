"""The batched assembly simulator (thesis section 3.2)."""

from warp_assembly.sim.params import SimParams
from warp_assembly.sim.simulator import STATUS_NAMES, AssemblySim, SimState

__all__ = ["AssemblySim", "SimParams", "SimState", "STATUS_NAMES"]
