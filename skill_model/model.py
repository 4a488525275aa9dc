"""The skill network π of Fig. 3.15: a sequence encoder (eq. 3.10–3.12) and an output head (eq. 3.15–3.18).

Inputs and labels are standardised with training-set statistics that are stored in the module's buffers
(and so in every checkpoint); :meth:`SkillModel.standardise_inputs` and :meth:`SkillModel.wrench_from_standard`
convert between physical units and the network's space.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import nn

from skill_model.features import (
    ROW_WIDTH,
    WRENCH_DIM,
    WRENCH_PAIRINGS,
    feature_columns,
    n_inputs,
    parse_features,
)
from skill_model.mdn import MDNHead, MeanHead, MixtureParams, mixture_mean, mixture_nll
from skill_model.standardise import Standardiser

CELLS = ("lstm", "gru", "mlp")
HEADS = ("mdn", "mse")

#: Encoder state: ``(h, c)`` each ``(1, B, m)`` for the LSTM, ``h (1, B, m)`` for the GRU, ``None`` for the MLP.
State = tuple[torch.Tensor, torch.Tensor] | torch.Tensor | None


@dataclass(frozen=True)
class ModelConfig:
    """Architecture of a skill model.

    ``cell``: ``"lstm"`` (the thesis' model), ``"gru"`` or ``"mlp"`` (memoryless, one tanh layer, the
    N = 0 baseline). ``head``: ``"mdn"`` (``k`` kernels) or ``"mse"`` (deterministic baseline).
    ``units`` is m; ``features`` the input subset of section 5.1.5; ``stride`` the number of recorded steps
    between two network steps (1 = the recording rate), which inference needs to step at the same rate.
    ``start_padding`` (network steps, 0 = the thesis' sampling): training prepends that many *rest rows*
    (the demo's first pose, zero twist, zero wrench) to every demonstration, so the first seconds of a demo
    become labels too (without it a label needs N full steps of history, and the first N · stride recorded
    steps never are one); inference primes a fresh world's encoder with as many rest rows of its start pose.
    ``wrench_pairing`` (training only; :func:`skill_model.features.pair_rows`): ``"same_frame"`` pairs each
    recorded state with the wrench applied after it (eq. 3.8 on the recorded frames; every shipped skill),
    ``"previous_step"`` with the wrench of the network step before it, as inference feeds ``f_h_prev``.
    """

    cell: str = "lstm"
    head: str = "mdn"
    units: int = 46
    k: int = 4
    features: tuple[str, ...] = field(default=("x", "x_dot", "f_h"))
    dropout: float = 0.1
    sigma_floor: float = 1e-3
    stride: int = 1
    start_padding: int = 0
    wrench_pairing: str = "same_frame"

    def __post_init__(self) -> None:
        object.__setattr__(self, "features", parse_features(self.features))
        if self.cell not in CELLS:
            raise ValueError(f"cell must be one of {CELLS}; got {self.cell!r}")
        if self.head not in HEADS:
            raise ValueError(f"head must be one of {HEADS}; got {self.head!r}")
        if self.units < 1 or self.k < 1 or self.stride < 1:
            raise ValueError(f"units, k and stride must be >= 1; got {self.units}, {self.k}, {self.stride}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must lie in [0, 1); got {self.dropout}")
        if self.start_padding < 0:
            raise ValueError(f"start_padding must be >= 0 network steps; got {self.start_padding}")
        if self.wrench_pairing not in WRENCH_PAIRINGS:
            raise ValueError(f"wrench_pairing must be one of {WRENCH_PAIRINGS}; got {self.wrench_pairing!r}")

    @property
    def n_inputs(self) -> int:
        """Width of ``x̂_t`` for the selected features."""
        return n_inputs(self.features)

    @property
    def encoding_width(self) -> int:
        """Width of the head's input: ``2m`` for ``[h_t, c_t]`` (eq. 3.15), else ``m``."""
        return 2 * self.units if self.cell == "lstm" else self.units

    def to_dict(self) -> dict:
        """Plain-Python form for checkpoints and JSON."""
        d = asdict(self)
        d["features"] = list(self.features)
        # checkpoints from before these options compare (and resume, and are recognised for reuse) as they did
        if d["start_padding"] == 0:
            d.pop("start_padding")
        if d["wrench_pairing"] == "same_frame":
            d.pop("wrench_pairing")
        return d


class SkillModel(nn.Module):
    """Many-to-one skill model: ``x̂_{t-N..t}`` -> mixture over ``ŷ_t = f_h_{t+1}``.

    ``inputs`` is the standardiser of the full 19-wide row ``[x, x_dot, f_h]`` and ``labels`` that of
    ``f_h`` (6), both fitted on the training split.
    """

    def __init__(self, config: ModelConfig, inputs: Standardiser, labels: Standardiser):
        super().__init__()
        self.config = config
        cols = feature_columns(config.features)
        if inputs.mean.shape != (ROW_WIDTH,) or labels.mean.shape != (WRENCH_DIM,):
            raise ValueError(
                f"standardisers must cover {ROW_WIDTH} input and {WRENCH_DIM} label features; "
                f"got {inputs.mean.shape} and {labels.mean.shape}"
            )
        self.register_buffer("columns", torch.as_tensor(cols))
        in_mean, in_std = inputs.tensors("cpu")
        out_mean, out_std = labels.tensors("cpu")
        self.register_buffer("in_mean", in_mean)
        self.register_buffer("in_std", in_std)
        self.register_buffer("out_mean", out_mean)
        self.register_buffer("out_std", out_std)
        m, n_in = config.units, config.n_inputs
        if config.cell == "lstm":
            self.encoder = nn.LSTM(n_in, m, batch_first=True)
        elif config.cell == "gru":
            self.encoder = nn.GRU(n_in, m, batch_first=True)
        else:
            self.encoder = nn.Linear(n_in, m)
        width = config.encoding_width
        self.head = MDNHead(width, config.k, WRENCH_DIM, config.sigma_floor) if config.head == "mdn" else MeanHead(width)

    # -- unit conversion -------------------------------------------------------------------------------
    def standardisers(self) -> tuple[Standardiser, Standardiser]:
        """The fitted ``(inputs (19,), labels (6,))`` standardisers held in the buffers."""
        return (
            Standardiser(self.in_mean.cpu().double().numpy(), self.in_std.cpu().double().numpy()),
            Standardiser(self.out_mean.cpu().double().numpy(), self.out_std.cpu().double().numpy()),
        )

    def standardise_inputs(self, rows: torch.Tensor) -> torch.Tensor:
        """Full rows ``(..., 19)`` in SI units -> selected, standardised inputs ``(..., n_inputs)``."""
        if rows.shape[-1] != ROW_WIDTH:
            raise ValueError(f"expected rows [x, x_dot, f_h] of width {ROW_WIDTH} in the last dim; got shape {tuple(rows.shape)}")
        return ((rows - self.in_mean) / self.in_std).index_select(-1, self.columns)

    def standardise_wrench(self, f_h: torch.Tensor) -> torch.Tensor:
        """Wrench ``(..., 6)`` [N, N m] -> standardised label space."""
        return (f_h - self.out_mean) / self.out_std

    def wrench_from_standard(self, z: torch.Tensor) -> torch.Tensor:
        """Standardised wrench ``(..., 6)`` -> ``f_h`` in [N, N m]."""
        return z * self.out_std + self.out_mean

    # -- network ---------------------------------------------------------------------------------------
    def encode(self, seq: torch.Tensor, state: State = None) -> tuple[torch.Tensor, State]:
        """Run the encoder over standardised ``seq (B, L, n_inputs)`` from ``state``.

        Returns the encoding of the last step, ``(B, encoding_width)`` — ``[h_t, c_t]`` of eq. (3.12) for
        the LSTM — and the new state. The memoryless MLP only reads the last step.
        """
        if seq.ndim != 3 or seq.shape[-1] != self.config.n_inputs:
            raise ValueError(
                f"expected standardised inputs of shape (B, L, {self.config.n_inputs}) for features "
                f"{','.join(self.config.features)}; got {tuple(seq.shape)}"
            )
        if self.config.cell == "lstm":
            _, (h, c) = self.encoder(seq, state)
            return torch.cat([h[-1], c[-1]], dim=-1), (h, c)
        if self.config.cell == "gru":
            _, h = self.encoder(seq, state)
            return h[-1], h
        return torch.tanh(self.encoder(seq[:, -1])), None

    def forward(
        self, seq: torch.Tensor, state: State = None, generator: torch.Generator | None = None
    ) -> tuple[MixtureParams, State]:
        """Mixture over the next standardised wrench for ``seq (B, L, n_inputs)``, and the encoder state.

        In training mode dropout (section 5.1.3) is applied to the encoding with masks drawn from
        ``generator``, so a run is reproducible from its own generator state.
        """
        encoding, state = self.encode(seq, state)
        p = self.config.dropout
        if self.training and p > 0:
            keep = torch.rand(encoding.shape, generator=generator, device=encoding.device) >= p
            encoding = encoding * keep / (1 - p)
        return self.head(encoding), state

    def loss(self, seq: torch.Tensor, label: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Training loss for ``seq (B, L, n_inputs)`` and standardised ``label (B, 6)``.

        NLL (eq. 3.19) for the MDN head, mean squared error for the deterministic baseline.
        """
        params, _ = self(seq, generator=generator)
        if self.config.head == "mdn":
            return mixture_nll(params, label)
        return (mixture_mean(params) - label).square().sum(-1).mean()
