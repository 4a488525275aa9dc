"""LSTM + Mixture-Density-Network assembly skills (thesis section 3.3): model, training, inference."""

from skill_model.checkpoint import (
                                   CheckpointError,
                                   export_inference_checkpoint,
                                   load_checkpoint,
                                   load_skill_model,
                                   model_from_payload,
)
from skill_model.curves import plot_curves, read_curve_csv, time_to_plateau, write_curve_csv
from skill_model.features import FEATURE_SETS, parse_features
from skill_model.mdn import MixtureParams, mixture_log_prob, mixture_mean, mixture_nll, sample_mixture
from skill_model.model import ModelConfig, SkillModel
from skill_model.params import THESIS_BUDGET_EXCEPTIONS, budget_for_k, count_parameters, units_for_budget
from skill_model.policy import SkillPolicy
from skill_model.sampler import SubsequenceSampler
from skill_model.standardise import Standardiser
from skill_model.training import TrainConfig, TrainResult, build_model, held_out_loss, train

__all__ = [
    "FEATURE_SETS",
    "THESIS_BUDGET_EXCEPTIONS",
    "MixtureParams",
    "ModelConfig",
    "SkillModel",
    "SkillPolicy",
    "Standardiser",
    "SubsequenceSampler",
    "TrainConfig",
    "TrainResult",
    "budget_for_k",
    "build_model",
    "count_parameters",
    "held_out_loss",
    "CheckpointError",
    "export_inference_checkpoint",
    "load_checkpoint",
    "load_skill_model",
    "mixture_log_prob",
    "mixture_mean",
    "mixture_nll",
    "model_from_payload",
    "parse_features",
    "plot_curves",
    "read_curve_csv",
    "sample_mixture",
    "time_to_plateau",
    "train",
    "units_for_budget",
    "write_curve_csv",
]
