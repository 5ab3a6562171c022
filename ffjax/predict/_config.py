"""Size and radius configuration of the QCNet-style model."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

__all__ = ["QCNetConfig", "TINY", "SMALL"]


@dataclass(frozen=True)
class QCNetConfig:
    """Hyper-parameters (defaults: the CPU-sized TINY config of the spec, 10 Hz).

    ``hist_steps`` counts history samples including now (21 = 2 s); step 0 only
    supplies the first motion vector. Radii are in metres, time spans in steps.
    """

    hidden: int = 32
    heads: int = 4
    head_dim: int = 8
    bands: int = 8
    map_layers: int = 1
    agent_layers: int = 1
    dec_layers: int = 1
    num_modes: int = 6
    num_recurrent: int = 3
    hist_steps: int = 21
    future_steps: int = 60
    step_dt: float = 0.1
    time_span: int = 5
    t2m_steps: int = 10
    r_pl2pl: float = 50.0
    r_pl2a: float = 30.0
    r_a2a: float = 30.0
    r_pl2m: float = 100.0
    r_a2m: float = 50.0
    dropout: float = 0.1
    anchor_stride: int = 5  # the refinement GRU reads every n-th proposal step (1 = all, as in QCNet)
    cv_prior: bool = False  # proposal = constant-velocity extrapolation + learned displacements (not in QCNet)

    def __post_init__(self):
        if self.future_steps % self.num_recurrent:
            raise ValueError(f"future_steps ({self.future_steps}) must be divisible by num_recurrent "
                             f"({self.num_recurrent})")
        if self.anchor_stride < 1 or self.future_steps % self.anchor_stride:
            raise ValueError(f"anchor_stride ({self.anchor_stride}) must be >= 1 and divide future_steps")
        if self.hist_steps < 2:
            raise ValueError(f"hist_steps must be >= 2, got {self.hist_steps}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict) -> "QCNetConfig":
        names = {f.name for f in dataclasses.fields(QCNetConfig)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"QCNetConfig: unknown fields {sorted(unknown)}")
        return QCNetConfig(**d)


TINY = QCNetConfig()
SMALL = QCNetConfig(hidden=64, heads=4, head_dim=16, bands=16, t2m_steps=20)
