"""Human-like scripted demonstrators and batched recording of demonstrations (thesis section 3.2.4)."""

from warp_assembly.demonstrators.operators import STRATEGIES, OperatorFamily, Operators, sample_operators
from warp_assembly.demonstrators.plans import IntentPlan, generic_plan, plan_for_task, toy_brick_plan
from warp_assembly.demonstrators.policy import MODES, DemonstratorConfig, HumanLikeDemonstrator
from warp_assembly.demonstrators.recorder import RecordConfig, RecordStats, record_demos

__all__ = [
    "STRATEGIES", "MODES", "OperatorFamily", "Operators", "sample_operators", "IntentPlan", "generic_plan",
    "plan_for_task", "toy_brick_plan", "DemonstratorConfig", "HumanLikeDemonstrator",
    "RecordConfig", "RecordStats", "record_demos",
]
