"""The per-pursuer observation o_i (53 values for N = 3): one table names every slot.

The paper names 38 values (position, ego velocity, heading, 8 + 8 lidar, v_guide, LKP, 3x3 patch,
agent ID); the other 15 are the project's choice, picked for the 10 -> 20 m zero-shot transfer:
everything the policy needs to act is either relative to the agent (body frame) or scaled by a
fixed physical range rather than by the arena, so a 20 m arena shows the policy familiar values;
only the absolute position is divided by the arena size (it tells where the walls are).

Baseline switches: `guidance="none"` zeroes v_guide and the A* distance (Vanilla MAPPO);
`guidance="euclidean"` fills them with straight-line values (Euclidean Guidance) — the caller
computes them, this module only lays the vector out.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jp
from jaxtyping import Array, Float

RANGE = 10.0  # m: lidar range, and the scale of relative positions and distances


class Slot(NamedTuple):
    name: str
    size: int
    frame: str  # "world", "body" or "-"
    normalisation: str
    named_by_paper: bool


def table(n_agents: int) -> tuple[Slot, ...]:
    """The observation slots in order. LKP and target slots are 0 when there is none."""
    return (
        Slot("position", 2, "world", "x / L, y / L", True),
        Slot("velocity", 2, "body", "(v_x, v_y) / v_max; v_y is 0 for a non-holonomic robot", True),
        Slot("heading", 2, "world", "(cos theta, sin theta)", True),
        Slot("wall_lidar", 8, "body", "distance / 10 m", True),
        Slot("mate_lidar", 8, "body", "distance / 10 m (10 m: no teammate)", True),
        Slot("v_guide", 2, "body", "unit vector to the A* waypoint (0 when guidance is off)", True),
        Slot("lkp", 2, "body", "(LKP - p) / 10 m, 0 without a valid LKP", True),
        Slot("patch", 9, "world", "3x3 belief cells around p: -1 unknown, 0 free, 1 occupied (cell = map resolution)", True),
        Slot("agent_id", n_agents, "-", "one-hot", True),
        Slot("lkp_valid", 1, "-", "1 if a valid LKP exists", False),
        Slot("lkp_age", 1, "-", "steps since seen / LKP expiry, 1 without LKP", False),
        Slot("target_visible", 1, "-", "1 if this pursuer sees the evader", False),
        Slot("target", 2, "body", "(p_e - p) / 10 m while visible, else 0", False),
        Slot("mode", 2, "-", "one-hot (Pursuit, Exploration)", False),
        Slot("phase", 3, "-", "one-hot (Assign, Approach, Sweep)", False),
        Slot("subgoal", 2, "body", "(g - p) / 10 m", False),
        Slot("astar_distance", 1, "-", "D_A* / 10 m, clipped to 5 (0 when guidance is off)", False),
        Slot("prev_action", 2, "-", "(dtheta / 0.6, dv / 0.4)", False),
    )


def size(n_agents: int) -> int:
    return sum(s.size for s in table(n_agents))


def build(parts: dict[str, Float[Array, "n k"]], n_agents: int) -> Float[Array, "n obs"]:
    """Concatenates named parts (each (n_agents, slot size)) in table order, checking names and shapes."""
    slots = table(n_agents)
    names = [s.name for s in slots]
    if sorted(parts) != sorted(names):
        missing, extra = sorted(set(names) - set(parts)), sorted(set(parts) - set(names))
        raise ValueError(f"observation parts do not match the table: missing {missing}, unexpected {extra}")
    for s in slots:
        if parts[s.name].shape != (n_agents, s.size):
            raise ValueError(f"observation part {s.name!r} must have shape ({n_agents}, {s.size}), got {parts[s.name].shape}")
    return jp.concatenate([parts[s.name] for s in slots], axis=-1)
