"""Typed configuration of C-NTFields / P-NTFields: one frozen dataclass, one table of
per-scenario values.

Lengths (``epsilon``, ``delta_sample``, ``d_min``/``d_max``, ``alpha``, ``goal_radius``) are in
the scenario's C-space units; the network itself sees configurations normalised isotropically
to ``[-0.5, 0.5]`` (the P-NTFields box) by the scenario's bounds (isotropic, so ``‖∇T‖`` and the speed do not change).
"""
from __future__ import annotations

import dataclasses
from typing import Any

from cmpbench.types import CmpbenchError

SPEED_MODELS = ("cntfields", "pntfields")


@dataclasses.dataclass(frozen=True)
class CNTFieldsConfig:
    speed_model: str = "cntfields"       # "cntfields": eq. 7-8; "pntfields": clipped linear
    # ---- speed model (paper eq. 7-8; P-NTFields clip for the ablation)
    epsilon: float = 0.05                # safety margin ε
    lam: float = 1.0                     # λ in S* = exp(-d² / (λ ε²))
    d_min: float = 0.005                 # P-NTFields clip bounds on the distance to the manifold
    d_max: float = 0.1
    speed_floor: float = 0.01            # numerical floor on S* (deep inside obstacles)
    # ---- data
    n_samples: int = 20000               # on-manifold configurations
    n_pairs: int = 100000                # start/goal pairs
    delta_sample: float = 0.1            # off-manifold perturbations have d_M < delta_sample
    off_fraction: float = 0.5            # probability that an endpoint is perturbed off M
    local_fraction: float = 0.3          # pairs whose goal is a near neighbour of the start
    local_neighbours: int = 32           # the neighbour is drawn from this many nearest samples
    obstacle_fraction: float = 0.0       # share of manifold samples drawn near/inside obstacles
    obstacle_margin: float = 2.0         # ... with |d_c| < obstacle_margin · ε
    obstacle_step: float = 0.5           # ... by tangent moves of up to this length from valid samples
    obstacle_rounds: int = 20            # ... and at most this many rounds of candidates
    crossing_fraction: float = 0.0       # pairs whose straight segment passes through an obstacle
    # ---- network (paper eq. 11-12)
    fourier_features: int = 128
    fourier_sigma: float = 1.0
    width: int = 64
    encoder_blocks: int = 1
    head_width: int = 64
    head_blocks: int = 2
    softplus_beta: float = 10.0
    symmetric_scale: float = 10.0        # smooth max/min (log-sum-exp) sharpness
    eta: float = 0.001                   # viscosity coefficient
    # ---- training
    epochs: int = 1500
    batches_per_epoch: int = 1           # random batch buffer: random mini-batches per epoch
    batch_size: int = 1000
    lr: float = 1e-3
    lr_final: float = 5e-4
    weight_decay: float = 0.1
    beta_start: float = 0.5              # progressive speed schedule S*_β = 1 - β + β S*
    beta_end: float = 1.0
    beta_flat: float = 0.2               # β = beta_start for this fraction of the epochs,
    beta_ramp_end: float = 0.9           # then linear to beta_end at this fraction
    val_every: int = 100                 # epochs between planning validations (selection)
    n_val_queries: int = 30              # train-split queries used for selection
    snapshot_every: int = 25             # divergence guard: epochs between snapshots
    guard_jump: float = 20.0             # a loss above guard_jump × recent median is a jump
    guard_max_retries: int = 8
    loss_normalise: bool = False         # P-NTFields: divide the loss by the previous epoch's
    threads: int = 2                     # torch threads while training: both cores of a 2-core CPU
                                         # (1 when other jobs share it); the count changes only float rounding
    compile_step: bool = True            # the training step through torch.compile (~1.5x at batch 1000, about
                                         # a minute to compile, needs a C++ compiler); changes only float rounding
    seed: int = 0
    # ---- planning (paper eq. 14)
    alpha: float = 0.02
    goal_radius: float = 0.04            # r_g
    max_iterations: int = 500

    def __post_init__(self) -> None:
        if self.speed_model not in SPEED_MODELS:
            raise CmpbenchError(f"speed_model {self.speed_model!r} is unknown; use one of {SPEED_MODELS}")
        for name in ("epsilon", "lam", "d_max", "delta_sample", "alpha", "goal_radius", "lr", "fourier_sigma"):
            if not getattr(self, name) > 0:
                raise CmpbenchError(f"config {name} must be > 0, got {getattr(self, name)}")
        for name in ("local_fraction", "off_fraction", "obstacle_fraction", "crossing_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise CmpbenchError(f"config {name} must lie in [0, 1], got {getattr(self, name)}")
        if self.local_fraction + self.crossing_fraction > 1:
            raise CmpbenchError("config local_fraction + crossing_fraction must not exceed 1")

    def replace(self, **overrides: Any) -> "CNTFieldsConfig":
        unknown = set(overrides) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise CmpbenchError(f"unknown C-NTFields config fields {sorted(unknown)}; "
                                f"known: {', '.join(f.name for f in dataclasses.fields(self))}")
        return dataclasses.replace(self, **overrides)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "CNTFieldsConfig":
        """Fields added after a checkpoint was written (``ADDED_FIELDS``) take the value that was
        the behaviour before they existed (their default unless ``VALUE_BEFORE_ADDED`` says
        otherwise); any other difference is an error."""
        names = {f.name for f in dataclasses.fields(cls)}
        missing, extra = names - set(data) - ADDED_FIELDS, set(data) - names
        if missing or extra:
            raise CmpbenchError(f"checkpoint config fields differ from this version's "
                                f"(missing {sorted(missing)}, extra {sorted(extra)})")
        data = {**{k: v for k, v in VALUE_BEFORE_ADDED.items() if k not in data}, **data}
        return cls(**data)


#: Data/training fields added later; their defaults reproduce the data and training before them,
#: except those in :data:`VALUE_BEFORE_ADDED`, which name the value that does.
ADDED_FIELDS = frozenset({"obstacle_fraction", "obstacle_margin", "obstacle_step", "obstacle_rounds",
                          "crossing_fraction", "loss_normalise", "threads", "compile_step"})
VALUE_BEFORE_ADDED: dict[str, Any] = {"compile_step": False}


#: Per-scenario values (everything else is the default above). Chosen from the scenario's
#: scale and tolerance, and checked on train queries only — never on test queries. A scenario
#: without a row gets :func:`derived_scales` from its own tolerance, resolution and goal radius.
SCENARIO_CONFIGS: dict[str, dict[str, Any]] = {
    "sphere-v1": dict(epsilon=0.1, lam=0.25, delta_sample=0.1, d_min=0.005, d_max=0.1,
                      alpha=0.015, goal_radius=0.03, max_iterations=400, epochs=1000,
                      obstacle_fraction=0.3, speed_floor=0.05, loss_normalise=True, lr_final=1e-4),
    "bunny-v1": dict(epsilon=0.02, lam=1.0, delta_sample=0.04, d_min=0.002, d_max=0.04,
                     alpha=0.005, goal_radius=0.01, max_iterations=500, epochs=2000, val_every=150),
    "geometric-v1": dict(epsilon=0.3, lam=1.0, delta_sample=0.5, d_min=0.03, d_max=0.5,
                         alpha=0.05, goal_radius=0.1, max_iterations=500, epochs=2000),
    # The obstacles in the data (planners/cntfields/RESULTS.md: train-split search); the network
    # of twice the default widths, 1500 epochs: the compute sweep's best on held-out train queries.
    "geometric-obstacles-v1": dict(epsilon=0.3, lam=1.0, delta_sample=0.5, d_min=0.03, d_max=0.5,
                                   alpha=0.05, goal_radius=0.1, max_iterations=500, epochs=1500, val_every=300,
                                   width=128, head_width=128, obstacle_fraction=0.3, obstacle_step=2.0,
                                   speed_floor=0.05, loss_normalise=True, lr_final=1e-4),
    # Arms: d_M in rad (cup tilt) or m + rad (door), clearance in m; sampling is IK (slow), so
    # fewer samples and pairs.
    "cup-v1": dict(epsilon=0.05, lam=1.0, delta_sample=0.1, d_min=0.005, d_max=0.1, n_samples=2000,
                   n_pairs=20000, alpha=0.01, goal_radius=0.02, max_iterations=600, epochs=1500, val_every=250,
                   obstacle_fraction=0.3, speed_floor=0.05, loss_normalise=True, lr_final=1e-4),
    "door-v1": dict(epsilon=0.02, lam=1.0, delta_sample=0.04, d_min=0.002, d_max=0.04, n_samples=3000,
                    n_pairs=20000, alpha=0.01, goal_radius=0.02, max_iterations=1500, epochs=1500, val_every=150,
                    obstacle_fraction=0.3, speed_floor=0.05, loss_normalise=True, lr_final=1e-4),
    # The manipulation problems beyond the paper: cup-v1's recipe, with the length scales of the
    # arm scenario whose constraint and tolerance they share (the tray: cup-v1's tilt; the
    # closed chain: door-v1's 1 cm pose tolerance).
    "panda-tray-v1": dict(epsilon=0.05, lam=1.0, delta_sample=0.1, d_min=0.005, d_max=0.1, n_samples=2000,
                          n_pairs=20000, alpha=0.01, goal_radius=0.02, max_iterations=600, epochs=1500, val_every=250,
                          obstacle_fraction=0.3, speed_floor=0.05, loss_normalise=True, lr_final=1e-4),
    "dual-ur5e-box-v1": dict(epsilon=0.02, lam=1.0, delta_sample=0.04, d_min=0.002, d_max=0.04, n_samples=2000,
                             n_pairs=20000, alpha=0.01, goal_radius=0.02, max_iterations=1500, epochs=1500,
                             val_every=250, obstacle_fraction=0.3, speed_floor=0.05, loss_normalise=True, lr_final=1e-4),
}


#: Named training scales. ``cpu`` is the per-scenario recipe above (what the committed
#: checkpoints use); ``paper`` is the P-NTFields scale (as in its arm code: a width-128 encoder
#: with 2 residual blocks, a width-256 time head with 3 blocks, up to 6 random batches of 10k
#: pairs per epoch), sized to train in ≤ 10 min on one GPU — P-NTFields itself runs 10 000 such
#: epochs (6·10⁸ pair passes, ~400× the cpu recipe's cup-v1 training); ``tiny`` is a
#: seconds-long smoke run of the whole pipeline (tests).
PRESETS: dict[str, dict[str, Any]] = {
    "cpu": {},
    "paper": dict(width=128, encoder_blocks=2, head_width=256, head_blocks=3, batch_size=10000, batches_per_epoch=6,
                  n_pairs=300000, epochs=3000, val_every=250, n_val_queries=100),
    "tiny": dict(width=16, head_width=16, head_blocks=1, fourier_features=16, n_samples=300, n_pairs=2000,
                 batch_size=200, batches_per_epoch=2, epochs=6, val_every=3, n_val_queries=2, max_iterations=20,
                 obstacle_rounds=2, compile_step=False),
}


def derived_scales(scenario) -> dict[str, Any]:
    """The length scales of a scenario without a row in :data:`SCENARIO_CONFIGS`, from what it
    declares (the table's rows follow the same proportions to within a factor of about two):
    the margin ``ε`` and the off-manifold band from its tolerance ``δ`` (``ε = 2.5 δ``, samples
    up to ``5 δ`` off the manifold, P-NTFields' clip at a 20th of that), the planning step from
    its resolution and the planner's goal radius half the scenario's."""
    delta = float(scenario.tolerance)
    return dict(epsilon=2.5 * delta, delta_sample=5 * delta, d_min=0.25 * delta, d_max=5 * delta,
                alpha=float(scenario.resolution), goal_radius=0.5 * float(scenario.goal_radius))


def config_for(scenario, speed_model: str, preset: str = "cpu", **overrides: Any) -> CNTFieldsConfig:
    """The configuration for one scenario (a scenario or its registered id): defaults, then its
    row of the table (or, for a scenario without one, :func:`derived_scales`), then the
    ``preset``'s scale, then ``overrides``."""
    if preset not in PRESETS:
        raise CmpbenchError(f"preset {preset!r} is unknown; use one of {sorted(PRESETS)}")
    scenario_id = scenario if isinstance(scenario, str) else scenario.id
    if scenario_id in SCENARIO_CONFIGS:
        row = SCENARIO_CONFIGS[scenario_id]
    else:
        if isinstance(scenario, str):
            from cmpbench.registry import make_scenario

            scenario = make_scenario(scenario)
        row = derived_scales(scenario)
    base = CNTFieldsConfig(speed_model=speed_model)
    return base.replace(**row).replace(**PRESETS[preset]).replace(**overrides)
