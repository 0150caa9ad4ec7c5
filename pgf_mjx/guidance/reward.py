"""Composite reward r = r_mission + r_safety + r_guide + r_explore as small named terms.

Each term is a per-pursuer array; `total` sums them and a trainer logs each as `reward/<name>`.
Penalties are negative rewards whatever sign the paper writes. Weights the paper does not give are
the project's choice (`RewardConfig` defaults): ordinary capture +2000 (clean capture, with no
collision in the episode, +6000 as the paper says), static penalty -1 per step below 0.05 m/s,
lambda_pot = 1 per metre of A* distance, lambda_align = 0.5, exploration +0.5 per newly observed
cell and +1 per metre of progress to the assigned sub-goal. Every pursuer receives the team's
capture bonus. The time and collision weights come from the curriculum stage.

Two terms beyond the paper, both off (0) by default and in every committed policy, aimed at the
episodes in which the target is never seen (the evader perceives pursuers at 4 m, they detect it at
R_fov = 2 m): `sighting`, a team bonus on each step the team acquires the target (some pursuer sees
it while the team held no valid LKP: the first sighting of an episode, or one after the LKP
expired), and `exposure`, a per-pursuer penalty on each step the evader perceives that pursuer
while the team neither sees the target nor holds a valid LKP (the steps it flees unseen).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jp
from jaxtyping import Array, Bool, Float

from pgf_mjx.guidance.curriculum import Stage


POTENTIAL_AT = ("cell", "point")
"""Where Phi reads the A* distance field (`RewardConfig.potential_at`): the agent's cell or its position."""

TERMS = ("time", "capture", "collision", "static", "potential", "align", "explore", "sighting", "exposure")
"""The names of `terms`' entries, in order (logged as `reward/<name>`)."""


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    gamma: float = 0.99  # the discount of the potential shaping (the learner's gamma)
    clean_capture: float = 6000.0
    capture: float = 2000.0
    static: float = -1.0
    static_speed: float = 0.05  # m/s below which a pursuer counts as static
    potential: float = 1.0  # lambda_pot
    align: float = 0.5  # lambda_align
    new_cell: float = 0.5
    progress: float = 1.0
    max_distance: float = 60.0  # A* distances are clipped here so unreachable goals stay finite
    # where Phi reads the A* distance field: "cell" = the value of the agent's cell (D_A* of the
    # cell, constant across it: the potential moves in 0.25 m steps, how the committed policies were
    # trained), "point" = `astar.point_distance`, which changes with the position inside a cell
    potential_at: str = "cell"
    sighting: float = 0.0  # team bonus per acquisition of the target (>= 0; 0 = off)
    exposure: float = 0.0  # per step a pursuer is perceived by the evader, unseen by the team (<= 0; 0 = off)

    def __post_init__(self):
        if self.potential_at not in POTENTIAL_AT:
            raise ValueError(f"potential_at must be one of {POTENTIAL_AT}, got {self.potential_at!r}")
        if not self.sighting >= 0:  # also refuses nan
            raise ValueError(f"reward.sighting is a bonus: give a value >= 0 (0 = off), got {self.sighting!r}")
        if not self.exposure <= 0:
            raise ValueError(f"reward.exposure is a penalty: give a value <= 0 (0 = off), got {self.exposure!r}")


def potential(astar_distance: Float[Array, " n"], cfg: RewardConfig) -> Float[Array, " n"]:
    """Phi(s) = -D_A*(p, g), clipped at `max_distance` (unreachable goals)."""
    return -jp.minimum(astar_distance, cfg.max_distance)


def terms(
    stage: Stage,
    cfg: RewardConfig,
    *,
    captured: Bool[Array, ""],
    episode_collisions: Float[Array, ""],
    collided: Bool[Array, " n"],
    speed: Float[Array, " n"],
    phi: Float[Array, " n"],
    phi_next: Float[Array, " n"],
    v_guide: Float[Array, "n 2"],
    exploring: Bool[Array, " n"],
    new_cells: Float[Array, " n"],
    goal_progress: Float[Array, " n"],
    acquired: Bool[Array, ""],
    exposed: Bool[Array, " n"],
) -> dict[str, Float[Array, " n"]]:
    """The named reward terms of one step, per pursuer.

    Args:
      phi, phi_next: potential before and after the step, both for the step's sub-goal (when the
        sub-goal switched, both use the new one, so the shaping stays potential-based).
      v_guide: body-frame guidance vector; a pursuer's velocity is (speed, 0) in its body frame.
      new_cells: cells this pursuer's sensing observed for the first time this step.
      goal_progress: decrease of the distance to the assigned sub-goal this step (m).
      acquired: the team acquired the target this step (see the module docstring).
      exposed: the evader perceives this pursuer while the team has no sighting or valid LKP.
    """
    n = speed.shape[0]
    ones = jp.ones((n,))
    clean = episode_collisions == 0
    bonus = jp.where(captured, jp.where(clean, cfg.clean_capture, cfg.capture), 0.0)
    explore = stage.exploration_scale * (cfg.new_cell * new_cells + cfg.progress * goal_progress)
    return {
        "time": stage.time_penalty * ones,
        "capture": bonus * ones,
        "collision": stage.collision_penalty * collided.astype(jp.float32),
        "static": cfg.static * (speed < cfg.static_speed).astype(jp.float32),
        "potential": cfg.potential * (cfg.gamma * phi_next - phi),
        "align": cfg.align * jp.clip(speed * v_guide[:, 0], 0.0, 1.0) * speed,
        "explore": jp.where(exploring, explore, 0.0),
        "sighting": cfg.sighting * acquired.astype(jp.float32) * ones,
        "exposure": cfg.exposure * exposed.astype(jp.float32),
    }


def total(named: dict[str, Float[Array, " n"]]) -> Float[Array, " n"]:
    return sum(named.values())
