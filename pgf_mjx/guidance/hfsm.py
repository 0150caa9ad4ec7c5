"""Hierarchical finite state machine of each pursuer (PGF-MAPPO, Methodology D).

Top level, per pursuer:
- Pursuit while the target is visible to the team or a valid Last Known Position (LKP) exists; the
  sub-goal is the target's position (visible) or the LKP.
- Exploration otherwise, with a sub-FSM:
  ASSIGN (request a sub-goal from the allocator; locked once granted) -> APPROACH (A* guidance until
  within `approach_radius` = 2.0 m of it) -> SWEEP (local greedy coverage until the caller reports
  the neighbourhood mapped, or `sweep_steps` steps) -> ASSIGN again (unlock and request).

LKP memory (project choice): one LKP shared by the team, as the paper's central allocator implies
communication. It is set whenever any pursuer sees the target, ages by one per step, and stops
being valid after `lkp_expiry` steps or once a pursuer reaches it (within `lkp_reached`) without
seeing the target. Entering Pursuit drops an exploration lock: back in Exploration the agent
requests anew.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jp
from flax import struct
from jaxtyping import Array, Bool, Float, Int

PURSUIT, EXPLORATION = 0, 1
ASSIGN, APPROACH, SWEEP = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class HFSMConfig:
    approach_radius: float = 2.0  # m: Approach -> Sweep (paper's d_approach)
    sweep_steps: int = 10  # step limit of a Local Sweep (was 15; chosen with the PID gains of `pid.PIDGains` on 20x20 coverage, README)
    lkp_expiry: int = 25  # steps (5 s) an unseen LKP stays valid
    lkp_reached: float = 0.5  # m: reaching the LKP without seeing the target invalidates it
    # Pursuit sub-goals lead the target (project choice): the team estimates the target's velocity
    # from consecutive sightings, dead-reckons the LKP, and each pursuer aims where the target will
    # be when it could get there (time-to-go = distance / pursuer_speed, at most lead_max s), so
    # pursuers coming from different sides converge instead of trailing it. lead_max = 0: plain
    # target / LKP.
    lead_max: float = 2.0  # s
    pursuer_speed: float = 1.2  # m/s, for the time-to-go
    control_dt: float = 0.2  # s


@struct.dataclass
class HFSMState:
    mode: Int[Array, " n"]  # PURSUIT or EXPLORATION
    phase: Int[Array, " n"]  # ASSIGN, APPROACH or SWEEP (meaningful in Exploration)
    subgoal: Float[Array, "n 2"]  # current sub-goal (target, LKP or allocated frontier goal)
    explore_goal: Float[Array, "n 2"]  # the locked allocator goal
    sweep_count: Int[Array, " n"]  # steps spent in the current sweep
    lkp: Float[Array, " 2"]  # team's last known target position
    lkp_age: Int[Array, ""]  # steps since the target was last seen
    lkp_valid: Bool[Array, ""]
    lkp_velocity: Float[Array, " 2"]  # estimated target velocity at the last sighting (m/s)

    @property
    def requesting(self) -> Bool[Array, " n"]:
        """Agents that ask the allocator for a new sub-goal this step."""
        return (self.mode == EXPLORATION) & (self.phase == ASSIGN)


def init_hfsm(agent_xy: Float[Array, "n 2"]) -> HFSMState:
    n = agent_xy.shape[0]
    return HFSMState(
        mode=jp.full((n,), EXPLORATION, jp.int32), phase=jp.full((n,), ASSIGN, jp.int32),
        subgoal=agent_xy, explore_goal=agent_xy, sweep_count=jp.zeros((n,), jp.int32),
        lkp=jp.zeros((2,)), lkp_age=jp.int32(0), lkp_valid=jp.bool_(False), lkp_velocity=jp.zeros((2,)),
    )


def update_target_memory(
    h: HFSMState,
    agent_xy: Float[Array, "n 2"],
    target_visible: Bool[Array, " n"],
    target_xy: Float[Array, " 2"],
    cfg: HFSMConfig,
) -> HFSMState:
    """Refreshes the LKP and the top-level mode from this step's detections."""
    seen = jp.any(target_visible)
    # velocity from two consecutive sightings (smoothed); kept through a gap while the LKP is
    # valid; unknown (0) at a sighting with no valid LKP before it
    consecutive = seen & h.lkp_valid & (h.lkp_age == 0)
    measured = (target_xy - h.lkp) / cfg.control_dt
    velocity = jp.where(
        consecutive, 0.5 * (h.lkp_velocity + measured), jp.where(seen & ~h.lkp_valid, 0.0, h.lkp_velocity)
    )
    age = jp.where(seen, 0, h.lkp_age + 1)
    lkp = jp.where(seen, target_xy, h.lkp)
    reached = jp.any(jp.linalg.norm(agent_xy - lkp, axis=-1) < cfg.lkp_reached)
    valid = seen | (h.lkp_valid & (age <= cfg.lkp_expiry) & ~reached)
    pursuit = seen | valid
    mode = jp.where(pursuit, PURSUIT, EXPLORATION) * jp.ones_like(h.mode)
    # a lock does not survive a pursuit: back in Exploration the agent requests anew
    phase = jp.where(mode == PURSUIT, ASSIGN, h.phase)
    estimate = lkp + velocity * (age * cfg.control_dt)
    lead = jp.clip(jp.linalg.norm(agent_xy - estimate, axis=-1) / cfg.pursuer_speed, 0.0, cfg.lead_max)
    aim = estimate + velocity * lead[:, None]
    subgoal = jp.where(pursuit, aim, h.subgoal)
    return h.replace(
        mode=mode, phase=phase, subgoal=subgoal, lkp=lkp, lkp_age=age, lkp_valid=valid, lkp_velocity=velocity
    )


def update_exploration(
    h: HFSMState,
    agent_xy: Float[Array, "n 2"],
    new_goal: Float[Array, "n 2"],
    granted: Bool[Array, " n"],
    sweep_done: Bool[Array, " n"],
    cfg: HFSMConfig,
) -> HFSMState:
    """Advances the Exploration sub-FSM after the allocator answered `requesting` agents.

    Args:
      new_goal, granted: the allocator's goals and which requesting agents got one.
      sweep_done: per agent, the neighbourhood of its sweep is mapped (computed by the caller).
    """
    exploring = h.mode == EXPLORATION
    got = exploring & (h.phase == ASSIGN) & granted
    goal = jp.where(got[:, None], new_goal, h.explore_goal)
    phase = jp.where(got, APPROACH, h.phase)
    near = jp.linalg.norm(agent_xy - goal, axis=-1) < cfg.approach_radius
    start_sweep = exploring & (phase == APPROACH) & near
    phase = jp.where(start_sweep, SWEEP, phase)
    count = jp.where(start_sweep, 0, jp.where(exploring & (phase == SWEEP), h.sweep_count + 1, h.sweep_count))
    finish = exploring & (phase == SWEEP) & (sweep_done | (count >= cfg.sweep_steps))
    phase = jp.where(finish, ASSIGN, phase)
    subgoal = jp.where(exploring[:, None], goal, h.subgoal)
    return h.replace(phase=jp.where(exploring, phase, h.phase), explore_goal=goal, subgoal=subgoal, sweep_count=count)
