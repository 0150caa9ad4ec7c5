"""The methods of Table I, in the paper's order: one registry for training (`train/mjx_train.py
--method NAME`) and evaluation (`python -m pgf_mjx.evaluate --methods NAME`)."""

from __future__ import annotations

import dataclasses
from typing import Any


@dataclasses.dataclass(frozen=True)
class Method:
    label: str
    paper: dict[int, tuple[float, int]]  # Table I of the paper: (SR, mean capture steps) per arena size
    checkpoint: str | None = None  # policy folder under the evaluator's --checkpoints (None: the PID controller)
    # a learned method's training settings, `learn.config` override keys (None: not trained, e.g. PID or an ablation)
    train: tuple[tuple[str, Any], ...] | None = None
    # `PGFConfig` switches set at evaluation over the policy's own (an ablation of a trained policy)
    switches: tuple[tuple[str, Any], ...] = ()


METHODS: dict[str, Method] = {
    "pid": Method("PID (Rule)", {10: (1.00, 55), 15: (0.96, 164), 20: (0.42, 186)}),
    "vanilla_mappo": Method("Vanilla MAPPO", {10: (1.00, 62), 15: (0.60, 134), 20: (0.42, 144)},
                            "vanilla_mappo", (("layer.guidance", "none"),)),
    # RND's intrinsic reward (normalised to ~1 per step) x 0.005 = ~0.5 raw reward per step, the
    # size of one newly observed cell's bonus
    "mappo_rnd": Method("MAPPO + RND", {10: (1.00, 44), 15: (0.56, 132), 20: (0.48, 255)},
                        "mappo_rnd", (("layer.guidance", "none"), ("rnd_coef", 0.005))),
    "euclidean": Method("Euclidean Guidance", {10: (1.00, 46), 15: (0.84, 170), 20: (0.48, 213)},
                        "euclidean", (("layer.guidance", "euclidean"),)),
    "no_suppression": Method("w/o Angle Suppression", {}, "pgf_mappo", switches=(("suppression", False),)),
    "pgf_mappo": Method("PGF-MAPPO (Ours)", {10: (1.00, 45), 15: (0.98, 157), 20: (0.54, 176)}, "pgf_mappo", ()),
}

TRAINED = tuple(name for name, m in METHODS.items() if m.train is not None)
"""The learned methods, each trained by the same preset with its own `train` settings."""


def train_overrides(name: str | None) -> dict[str, Any]:
    """A learned method's training settings (none for `None`); other names fail with the valid ones."""
    if name is None:
        return {}
    if name not in TRAINED:
        raise ValueError(f"unknown learned method {name!r}; methods: {sorted(TRAINED)}")
    return dict(METHODS[name].train)
