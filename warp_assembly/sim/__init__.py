"""The batched assembly simulator (thesis section 3.2)."""

from warp_assembly.sim.params import SimParams
from warp_assembly.sim.simulator import AssemblySim, SimState
from warp_assembly.sim.status import Status, status_name

__all__ = ["AssemblySim", "SimParams", "SimState", "Status", "status_name"]
