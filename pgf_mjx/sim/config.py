"""Typed configuration of the simulator: every number of the paper and of the project's choices, with
its default (docs/simulation.md)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Static configuration of one `PursuitEnv` (changing it means recompiling the step).

    Runtime parameters that the curriculum changes (R_fov, evader speed) live in `EnvParams`
    inside the state instead.
    """

    # arena
    arena_size: float = 10.0  # 10 (fixed training layout), 15 or 20 (random layouts of `layout_family`)
    layout_set: str = "train"  # "train": the fixed 10x10 map; "eval": seeds EVAL_SEED_OFFSET+i; "dev": seeds layout_seed+i
    n_layouts: int = 1  # layouts in the bank (ignored for "train")
    layout_seed: int = 0  # first seed of a "dev" bank (a fine-tune can train on dev seeds a dev evaluation does not use)
    layout_family: str = "dense"  # layout.FAMILIES of the 15/20 m banks: "dense" (Table I) or "boulders"
    max_obstacles: int | None = None  # obstacle slots; None: the most any layout of the bank has
    n_spawn_configs: int = 64  # precomputed valid spawn configurations per layout
    # team
    n_pursuers: int = 3
    # time
    control_dt: float = 0.2
    n_substeps: int = 4
    max_steps: int = 512
    # action model (the paper: a = [dtheta, dv])
    max_turn: float = 0.6  # rad per control step
    max_accel: float = 0.4  # m/s per control step
    pursuer_v_max: float = 1.2
    # collisions
    head_on_damping: float = 0.2  # speed factor after a head-on impact with static geometry
    glancing_damping: float = 0.9  # speed factor after a glancing impact
    head_on_angle: float = math.pi / 4  # impact is head-on when heading is within this of the surface normal
    repulsion_radius: float = 0.6
    repulsion_accel: float = 4.0  # m/s^2 at zero distance, falling linearly to 0 at repulsion_radius
    # sensing
    lidar_range: float = 10.0
    fov_half_angle: float = math.pi  # target-detection sector half-angle; pi = all around
    # task
    capture_radius: float = 0.8
    # default runtime parameters (see EnvParams)
    r_fov: float = 2.0
    evader_v_max: float = 1.3
    # evader (scripted; frozen once the simulator core lands, see pgf_mjx/sim/evader.py)
    evader_perception_range: float = 4.0
    # MJX collision limits (custom numerics); None leaves MJX's defaults (every pair, every contact)
    max_contact_points: int | None = None
    max_geom_pairs: int | None = None

    def __post_init__(self):
        if self.layout_set not in ("train", "eval", "dev"):
            raise ValueError(f"layout_set must be 'train', 'eval' or 'dev', got {self.layout_set!r}")
        if self.layout_set == "train" and self.arena_size != 10.0:
            raise ValueError(
                f"the fixed training layout is 10x10; for arena_size={self.arena_size} "
                "use layout_set='eval' (or 'dev')"
            )
        if self.n_pursuers < 1:
            raise ValueError(f"n_pursuers must be >= 1, got {self.n_pursuers}")
        if self.n_substeps < 1 or self.control_dt <= 0:
            raise ValueError("n_substeps must be >= 1 and control_dt > 0")
        if self.physics_dt > 0.05 + 1e-9:
            # at 1.2-1.3 m/s a longer substep moves a robot past the 5 cm contact margin before
            # MJX sees the contact, and it ends up inside an obstacle
            raise ValueError(
                f"control_dt / n_substeps = {self.physics_dt:.3f} s is too long for contacts; "
                f"use n_substeps >= {math.ceil(self.control_dt / 0.05 - 1e-9)}"
            )
        if self.n_layouts < 1:
            raise ValueError(f"n_layouts must be >= 1, got {self.n_layouts}")
        from pgf_mjx.sim.layout import FAMILIES, check_dev_seeds

        if self.layout_family not in FAMILIES:
            raise ValueError(f"layout_family must be one of {', '.join(FAMILIES)}, got {self.layout_family!r}")
        if self.layout_family != "dense" and self.layout_set == "train":
            raise ValueError(
                f"layout_family={self.layout_family!r} needs 15 or 20 m layouts (layout_set 'eval' or 'dev'); "
                "the 10 m training map is one fixed layout"
            )

        if self.layout_seed != 0 and self.layout_set != "dev":
            raise ValueError(
                f"layout_seed={self.layout_seed} only applies to layout_set='dev', got {self.layout_set!r} "
                "(10 m is the one fixed map; dev banks are 15 or 20 m)"
            )
        check_dev_seeds(self.layout_seed, self.n_layouts, "layout_seed")
        if not 0 < self.fov_half_angle <= math.pi:
            raise ValueError(f"fov_half_angle must be in (0, pi], got {self.fov_half_angle}")

    @property
    def physics_dt(self) -> float:
        return self.control_dt / self.n_substeps

    def replace(self, **overrides: Any) -> "EnvConfig":
        """Returns a copy with `overrides`; unknown keys raise with the list of valid ones."""
        return dataclasses.replace(self, **_checked(type(self), overrides))


def _checked(cls: type, overrides: dict[str, Any]) -> dict[str, Any]:
    """`overrides` of the dataclass `cls`, after checking that each key is a field and that a value
    is of its field's kind: a flag takes a bool, a name a string, and a number is never a string
    (so a misspelt `suppression=flase` is an error, not a truthy string)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise ValueError(f"unknown {cls.__name__} keys {unknown}; valid keys: {sorted(fields)}")
    for key, value in overrides.items():
        default = fields[key].default
        if isinstance(default, bool):
            ok, kind = isinstance(value, (bool, np.bool_)), "True or False"
        elif isinstance(default, str):
            ok, kind = isinstance(value, str), "a string"
        elif isinstance(default, (int, float)):
            ok, kind = not isinstance(value, str), "a number"
        else:
            continue
        if not ok:
            raise ValueError(f"{cls.__name__}.{key} takes {kind} (default {default!r}), got {value!r}")
    return overrides


def make_config(**overrides: Any) -> EnvConfig:
    """`EnvConfig` with overrides; unknown keys fail loudly."""
    return EnvConfig(**_checked(EnvConfig, overrides))


def arena_config(arena_size: float, n_layouts: int = 64, layout_set: str = "eval", **overrides: Any) -> EnvConfig:
    """The standard config of an arena size: the fixed training map for 10 m, `n_layouts`
    layouts of `layout_set` ("eval", or "dev" for training) for 15 and 20 m (a "dev" bank from
    seed `layout_seed`, an override, default 0)."""
    if float(arena_size) == 10.0:
        return make_config(**overrides)
    return make_config(arena_size=float(arena_size), layout_set=layout_set, n_layouts=n_layouts, **overrides)
