"""The demonstration pipeline (thesis section 3.2.3-3.2.4): who steers the part, and what is kept.

- :mod:`~warp_assembly.demos.teach_device`: the teach-device model ``f_h = clip(K d)`` and input devices.
- :mod:`~warp_assembly.demos.teleop`: a person teleoperating the simulator, recorded as demonstrations.
- :mod:`~warp_assembly.demos.operators`, :mod:`~warp_assembly.demos.plans`,
  :mod:`~warp_assembly.demos.demonstrator`: batched human-like scripted operators, their intent plans
  and the policy that steers ``B`` worlds; :mod:`~warp_assembly.demos.recorder` records them.
- :mod:`~warp_assembly.demos.open_loop`: simple open-loop inputs (push, wiggle) for the simulator's demos.
- :mod:`~warp_assembly.demos.dataset`: the HDF5 demonstration datasets (robomimic layout);
  :mod:`~warp_assembly.demos.analysis` and :mod:`~warp_assembly.demos.plots`: what is in them.
"""

from warp_assembly.demos.demonstrator import MODES, DemonstratorConfig, HumanLikeDemonstrator
from warp_assembly.demos.operators import STRATEGIES, OperatorFamily, Operators, sample_operators
from warp_assembly.demos.plans import IntentPlan, generic_plan, plan_for_task, toy_brick_plan
from warp_assembly.demos.recorder import RecordConfig, RecordStats, record_demos

__all__ = [
    "STRATEGIES", "MODES", "OperatorFamily", "Operators", "sample_operators", "IntentPlan", "generic_plan",
    "plan_for_task", "toy_brick_plan", "DemonstratorConfig", "HumanLikeDemonstrator",
    "RecordConfig", "RecordStats", "record_demos",
]
