"""The PGF layer on top of the simulator: belief maps, HFSM, Directional Frontier Allocation, cached
A* guidance, composite reward and the per-pursuer observation, all in one jitted, vmappable step.

`PGFEnv(env, cfg)` wraps a `PursuitEnv` and keeps its API (`reset(key)`, `step(state, action)`,
pure and unbatched; agents on the leading axis). One step:

1. the simulator advances (`PursuitEnv.advance`); with `auto_reset`, ended episodes are replaced
   by fresh spawns before the one sensing pass (`AutoResetWrapper.restart`), as in Brax;
2. sensing updates the belief maps (lidar rays, FOV; `belief.update`), the LKP memory and mode
   (`hfsm.update_target_memory`), then the requesting agents get sub-goals from the allocator
   (`frontier.allocate`, matched jointly) and the Exploration sub-FSM advances; in Local Sweep the
   sub-goal is the nearest not-yet-searched cell near the locked goal (greedy coverage). A cell
   is searched once some FOV has covered it; with `search_memory` = m it counts as unsearched
   again m steps after the last FOV covered it (`Layer.search_age`), because the evader moves;
3. planning: each agent's distance field to its sub-goal (`astar.distance_field`, exact) is
   recomputed every `replan_every` = k steps, and cached in between. By default (`sync_replan`)
   all envs replan on the same steps (a tick counter carried through auto-resets) and the
   planning goal is latched from one replan to the next: under `vmap` the A* loop then runs on
   one step in k and costs nothing on the others. (With `sync_replan=False` an agent replans as
   soon as its sub-goal moves to another cell; in a large batch some agent always does, so the
   loop runs every step.) The path and the waypoint w* are read off the cached field every step
   (steepest descent from the agent's current cell), so they always start where the agent is;
   a fresh episode heads straight for its goals until its first replan;
4. reward: Phi = -D_A* looked up in the step's field (that of the planning goal after the step)
   at both the old and the new position (at the agent's cell; with `reward.potential_at` =
   "point", at the position itself, `astar.point_distance`), so gamma Phi(s') - Phi(s) is exact
   and, when the goal switched, uses the new goal for both values; on the step that ends an
   episode (whose field belongs to the next episode under auto-reset) the previous field is used
   for both;
5. the observation (`observation.table`).

Unknown cells are planned through as free (optimistic A*); an occupied cell is one a lidar ray hit.
The agent's own cell and its goal cell are always planned as free. Where no path exists (the
field is `UNREACHABLE` at the agent) the guidance falls back to the straight line and the
potential term of that step is 0, so a reachability flip never pays a 60 m jump ("point": where
no hop from the position reaches a cell with a path).

Guidance switches (`PGFConfig.guidance`): "astar" (PGF), "euclidean" (straight-line distance and
direction, obstacles ignored; no distance fields are computed), "none" (Vanilla MAPPO: v_guide,
D, phase and the sub-goal slots are zero; no potential, alignment or sub-goal-progress reward:
the mission, safety and new-cell exploration terms remain).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import jax
import jax.numpy as jp
import numpy as np
from flax import struct
from jaxtyping import Array, Bool, Float, Int

from pgf_mjx.guidance import astar, belief, curriculum, frontier, hfsm, observation, reward
from pgf_mjx.sim import layout
from pgf_mjx.guidance.batching import fold_vmaps
from pgf_mjx.sim.config import _checked
from pgf_mjx.sim.env import PursuitEnv, State
from pgf_mjx.guidance.grid import cell_of, sq_distance_to_centres
from pgf_mjx.sim.wrappers import AutoResetWrapper

GUIDANCE = ("astar", "euclidean", "none")
ALLOCATORS = ("dfa", "greedy")


@dataclasses.dataclass(frozen=True)
class PGFConfig:
    """Static configuration of the PGF layer (changing it recompiles the step)."""

    res: float = 0.25  # belief / planning cell side (m): 40x40 cells on 10x10, 80x80 on 20x20
    fused: bool = True  # teammates share one map (the paper's central allocator implies it)
    inflate: int = 0  # occupied cells grown by this many cells (8-neighbourhood) for planning (1 walled robots in: 25% unreachable on 20x20)
    replan_every: int = 3  # k: steps between distance-field refreshes
    field_kernel: str = "bits"  # astar.KERNELS: the distance field's relaxation kernel (same fields; speed only)
    # under vmap, the batch's distance fields converge with compaction (astar._converge: same fields;
    # speed only); False runs every field for as long as the batch's slowest needs
    field_compact: bool = True
    # under vmap, the allocator runs only on the envs that request when they are at most a quarter
    # of the batch (`_gated`: same results; speed only); False runs it on the whole batch whenever
    # any env requests. Both compactions gather across the batch they see: the trainer steps the
    # envs under `jax.shard_map` (`mappo.sharded_env_step`), so on several devices each gathers
    # within its own envs
    compact_allocation: bool = True
    # True: every env replans on the same steps (global tick % k == 0, carried through auto-resets)
    # and the planning goal is latched between them, so under vmap the A* loop runs on one step
    # in k and costs nothing on the others; False: each agent replans k steps after its last plan
    # and at once when its sub-goal moves to another cell (under vmap the loop then runs on every
    # step somewhere in a large batch)
    sync_replan: bool = True
    # serve allocation requests only on the replanning ticks (needs sync_replan): the allocator then
    # runs on one step in k under vmap. Off by default: its effect on speed and on the PID results
    # is not measured yet (the README's figures are without it)
    tick_allocation: bool = False
    lookahead: float = 1.5  # d_lookahead (m)
    direct_radius: float = 3.0  # m: a target seen this step closer than this is steered at directly
    path_cells: int = 12  # path steps read off the field each step (>= lookahead / res + 2)
    n_candidates: int | None = None  # K; None = 2 N
    suppression: bool = True  # 45 deg sector suppression, frontier.directional_fps (False: the "w/o Angle Suppression" ablation)
    w_angle: float = 2.0
    assigner: str = "auto"  # frontier.ASSIGNERS: the Hungarian step's method (exact either way; "auto" enumerates for small N, K)
    lock_radius: float = 1.0  # frontier cells this close to a teammate's locked goal are excluded
    allocator: str = "dfa"  # "dfa": Directional Frontier Allocation; "greedy": nearest frontier cell (no coordination)
    # informative frontier (project choice, beyond the paper): a candidate frontier cell must have at
    # least this fraction of the cells within `gain_radius` still unobserved-and-not-occupied
    # (0: every frontier cell is a candidate, the paper's DFA). The map's frontier comes from 10 m
    # lidar rays and runs far ahead of the 2 m detection disc: many of its cells sit next to space
    # the team has already searched, or in small lidar shadows; visiting them adds little coverage
    min_gain: float = 0.85  # 20x20 PID coverage, 16 dev layouts, default gains: steps to 80% 189 (0) / 185 (0.5) / 187 (0.7) / 172 (0.85)
    gain_radius: float = 2.0
    # re-search (project choice, beyond the paper): the evader moves, so a cell searched long ago
    # may hide it again. With search_memory = m > 0, a cell not in any FOV for m steps counts as
    # unsearched again in the gain window, the Local Sweep and the candidates: once the informative
    # frontier has fewer than N cells, the informative known-free cells join it (with min_gain = 0
    # there is no gain window, and re-search only shapes the Local Sweep). 0: searched once,
    # searched for good (the frontier alone)
    search_memory: int = 60  # 20x20 PID SR, 32 episodes on 16 dev layouts: 28% (0) / 53% (30) / 38% (45) / 56% (60) / 47% (90, 120)
    guidance: str = "astar"  # "astar", "euclidean" or "none"
    # with "astar": where the straight line from an agent to its sub-goal crosses no occupied cell
    # of its planning map (`astar.line_clear`), v_guide, w* and D are the straight line's (the
    # shortest path there) instead of the field's. Guidance only: Phi still reads the field
    line_of_sight: bool = False
    stale_confidence: float = 0.5  # once no frontier is left, free cells below this confidence are searched again
    sweep_radius: float = 2.0
    sweep_clearance: int = 2  # cells: sweep targets keep this far from occupied cells  # Local Sweep covers the unobserved cells this close to the locked goal
    map_rays: int = 32  # static rays per pursuer for the belief map and FOV occlusion (0: the 8 lidar rays)
    fov_free: bool = True  # the FOV disc marks cells free in the maps
    # occupancy of the maps: 0 sticky (one hit marks a cell occupied for good); k > 0 log-odds
    # counts (belief module docstring): a step's hit adds k, a free pass subtracts 1, clipped to
    # +-map_odds_cap, so false returns are outvoted instead of kept
    map_odds_hit: int = 0
    map_odds_cap: int = 8
    confidence_decay: float = 0.99
    stage: int = curriculum.N_STAGES - 1  # curriculum stage of `reset` (0-based; last = evaluation)
    auto_reset: bool = False  # Brax-style auto-reset inside `step` (for learners)
    search_only: bool = False  # the layer ignores the evader (coverage runs: pair with capture_radius=0)
    hfsm: hfsm.HFSMConfig = hfsm.HFSMConfig()
    reward: reward.RewardConfig = reward.RewardConfig()

    def __post_init__(self):
        if self.guidance not in GUIDANCE:
            raise ValueError(f"guidance must be one of {GUIDANCE}, got {self.guidance!r}")
        if self.line_of_sight and self.guidance != "astar":
            raise ValueError(f"line_of_sight shortcuts the A* guidance: it needs guidance='astar', got {self.guidance!r}")
        if self.allocator not in ALLOCATORS:
            raise ValueError(f"allocator must be one of {ALLOCATORS}, got {self.allocator!r}")
        if not self.res > 0:
            raise ValueError(f"res must be > 0 (m), got {self.res}")
        if self.tick_allocation and not self.sync_replan:
            raise ValueError("tick_allocation needs sync_replan=True (the ticks are the synchronized replans)")
        if self.assigner not in frontier.ASSIGNERS:
            raise ValueError(f"assigner must be one of {frontier.ASSIGNERS}, got {self.assigner!r}")
        if self.field_kernel not in astar.KERNELS:
            raise ValueError(f"field_kernel must be one of {astar.KERNELS}, got {self.field_kernel!r}")
        if self.inflate < 0:
            raise ValueError(f"inflate must be >= 0 cells, got {self.inflate}")
        if self.replan_every < 1:
            raise ValueError(f"replan_every must be >= 1, got {self.replan_every}")
        if self.path_cells < self.lookahead / self.res + 2:
            raise ValueError(
                f"path_cells={self.path_cells} cannot reach the {self.lookahead} m lookahead at "
                f"res={self.res}; use path_cells >= {math.ceil(self.lookahead / self.res + 2)}"
            )
        if self.map_odds_hit < 0:
            raise ValueError(f"map_odds_hit must be 0 (sticky occupancy) or >= 1 (log-odds), got {self.map_odds_hit}")
        if self.map_odds_hit > 0:
            belief.check_odds(self.map_odds_hit, self.map_odds_cap)
        if self.map_rays != 0 and self.map_rays < 8:
            raise ValueError(f"map_rays must be 0 (use the 8 lidar rays) or >= 8, got {self.map_rays}")
        if not 0 <= self.min_gain <= 1:
            raise ValueError(f"min_gain is a fraction of a window's cells, in [0, 1]; got {self.min_gain}")
        if not self.gain_radius >= self.res:
            raise ValueError(f"gain_radius must be >= res = {self.res} m (a window of at least 3x3 cells), got {self.gain_radius}")
        if self.search_memory < 0:
            raise ValueError(f"search_memory must be >= 0 steps (0: off), got {self.search_memory}")
        if self.n_candidates is not None and self.n_candidates < 1:
            raise ValueError(f"n_candidates must be >= 1 or None (2 N), got {self.n_candidates}")
        if not 0 <= self.stage < curriculum.N_STAGES:
            raise ValueError(f"stage must be in [0, {curriculum.N_STAGES - 1}], got {self.stage}")


def make_pgf_config(**overrides: Any) -> PGFConfig:
    """`PGFConfig` with overrides; unknown keys fail with the list of valid ones. A dotted key
    `hfsm.NAME` or `reward.NAME` sets one field of the nested config (e.g. from the command line:
    `--pgf hfsm.lkp_expiry=40`)."""
    flat = {k: v for k, v in overrides.items() if "." not in k}
    top = {f.name for f in dataclasses.fields(PGFConfig)}
    for key in flat.keys() - top:
        for outer, cls in (("hfsm", hfsm.HFSMConfig), ("reward", reward.RewardConfig)):
            if key in {f.name for f in dataclasses.fields(cls)}:
                raise ValueError(f"{key!r} is a field of {cls.__name__}, not of PGFConfig: use {outer}.{key}")
    for key in overrides.keys() - flat.keys():
        outer, inner = key.split(".", 1)
        if outer not in ("hfsm", "reward"):
            raise ValueError(f"dotted PGFConfig key {key!r}: only hfsm.NAME and reward.NAME are nested configs")
        base = flat.get(outer, getattr(PGFConfig, outer))
        if not dataclasses.is_dataclass(base):
            raise ValueError(f"{key!r} needs {outer} to be a config, got {outer}={base!r}")
        flat[outer] = dataclasses.replace(base, **_checked(type(base), {inner: overrides[key]}))
    return PGFConfig(**_checked(PGFConfig, flat))


@struct.dataclass
class Layer:
    """Everything the PGF layer remembers between steps, per pursuer."""

    belief: belief.BeliefState
    hfsm: hfsm.HFSMState
    field: Float[Array, "n h w"]  # cached distance field to `plan_goal` (m); zeros without A*
    plan_goal: Float[Array, "n 2"]  # the sub-goal the field is rooted at
    plan_age: Int[Array, " n"]  # steps since the field was computed
    path: Float[Array, "n p 2"]  # A* path from the agent's cell (world xy), read off the field
    waypoint: Float[Array, "n 2"]  # w*
    v_guide: Float[Array, "n 2"]  # body frame, unit (0 with guidance "none")
    guide_world: Float[Array, "n 2"]  # the same direction in the world frame
    distance: Float[Array, " n"]  # D to the sub-goal (A* or Euclidean, m; 0 with "none")
    reachable: Bool[Array, " n"]  # a path from the agent's cell to its sub-goal exists
    planned: Bool[Array, " n"]  # `field` holds a plan (False from a fresh episode to its first replan)
    prev_action: Float[Array, "n 2"]
    search_age: Int[Array, "h w"]  # steps since the team last had the cell in an FOV (capped at SEARCH_AGE_CAP)


SEARCH_AGE_CAP = 1 << 20  # "never searched" in `Layer.search_age` (steps; far above any episode)


@struct.dataclass
class PGFState:
    env: State
    layer: Layer
    stage: Int[Array, ""]  # curriculum stage index (runtime)
    tick: Int[Array, ""]  # steps since `reset`, through auto-resets (the replanning clock)
    obs: Float[Array, "n obs"]
    reward: Float[Array, " n"]
    info: dict  # "reward/<name>" (n,), "coverage", "new_cells" (team), "pursuit" (fraction),
    # "acquired" (team, 1 on a step the team acquired the target), "exposed" (n,: perceived by the evader unseen)

    # shortcuts for readers and renderers
    @property
    def belief(self) -> belief.BeliefState:
        return self.layer.belief

    @property
    def hfsm(self) -> hfsm.HFSMState:
        return self.layer.hfsm

    @property
    def path(self) -> Float[Array, "n p 2"]:
        return self.layer.path

    @property
    def waypoint(self) -> Float[Array, "n 2"]:
        return self.layer.waypoint

    @property
    def done(self) -> Bool[Array, ""]:
        return self.env.done

    @property
    def terminated(self) -> Bool[Array, ""]:
        """The step captured the evader (under auto-reset: the episode that just ended did)."""
        return self.env.terminated

    @property
    def truncated(self) -> Bool[Array, ""]:
        """The step hit the time limit without a capture (a learner bootstraps here)."""
        return self.env.truncated


def _straight(xy: Float[Array, "n 2"], goal: Float[Array, "n 2"], p: int) -> Float[Array, "n p 2"]:
    """`p` evenly spaced points from each agent to its goal (the path when there is no plan)."""
    return xy[:, None] + jp.linspace(0.0, 1.0, p)[None, :, None] * (goal - xy)[:, None]


def _grow(mask: Bool[Array, "... h w"], cells: int) -> Bool[Array, "... h w"]:
    """`mask` dilated by `cells` cells (8-neighbourhood) over its last two axes."""
    h, w = mask.shape[-2:]
    pad = [(0, 0)] * (mask.ndim - 2) + [(1, 1), (1, 1)]
    for _ in range(cells):
        p = jp.pad(mask, pad)
        mask = jp.any(jp.stack([p[..., 1 + di : 1 + di + h, 1 + dj : 1 + dj + w]
                                for di in (-1, 0, 1) for dj in (-1, 0, 1)]), axis=0)
    return mask


_GATE_SHARE = 4  # a compacted gate runs `fn` on at most 1 / _GATE_SHARE of its batch


def _gated(pred: Bool[Array, ""], fn: Callable[..., Any], fallback: Any, operands: tuple, compact: bool = True) -> Any:
    """`fn(*operands)` if `pred` else `fallback` (pytrees of arrays; `fn`'s output has the
    structure, shapes and dtypes of `fallback`; `fn` may close over constants and jit-traced values,
    not over values batched by an enclosing `vmap`).

    A `lax.cond` with a batched predicate runs both branches for every element. This is one
    `fold_vmaps` function instead: any (nested) `vmap` of it is one flat batch, in which `fn` runs
    not at all when no element needs it; with `compact`, only on the elements that need it when
    they are at most a quarter of the batch (gathered, then scattered back); otherwise on the
    whole batch, each element keeping `fallback` where its `pred` is False. The result is the same
    either way: `fn` sees each element's own operands."""

    def flat(pred: Bool[Array, "..."], fallback: Any, operands: tuple) -> Any:
        lead = jp.shape(pred)
        size = math.prod(lead)

        def fold(x: Array) -> Array:
            return x.reshape(size, *x.shape[len(lead):])

        p, fb, ops = fold(pred), jax.tree.map(fold, fallback), jax.tree.map(fold, operands)
        run = jax.vmap(lambda o: fn(*o))

        def keep(mask: Bool[Array, " k"], new: Any, old: Any) -> Any:
            """`new` (fn's output) where `mask`, else `old` (the fallback), leaf by leaf."""
            if jax.tree.structure(new) != jax.tree.structure(old) or any(
                (n.shape, n.dtype) != (o.shape, o.dtype) for n, o in zip(jax.tree.leaves(new), jax.tree.leaves(old))
            ):
                raise ValueError(f"_gated: fn's output {jax.tree.map(jax.typeof, new)} does not match "
                                 f"the fallback {jax.tree.map(jax.typeof, old)}")
            return jax.tree.map(lambda n, o: jp.where(mask.reshape(-1, *([1] * (n.ndim - 1))), n, o), new, old)

        def whole() -> Any:
            return keep(p, run(ops), fb)

        def part() -> Any:
            idx = jp.argsort(~p)[:cap]  # every element that needs `fn` (a permutation: distinct)
            sub = keep(p[idx], run(jax.tree.map(lambda x: x[idx], ops)), jax.tree.map(lambda x: x[idx], fb))
            return jax.tree.map(lambda old, new: old.at[idx].set(new, unique_indices=True), fb, sub)

        cap = size // _GATE_SHARE
        count = jp.sum(p)
        some = (lambda: jax.lax.cond(count <= cap, part, whole)) if compact and cap else whole
        out = jax.lax.cond(count == 0, lambda: fb, some)
        return jax.tree.map(lambda x: x.reshape(*lead, *x.shape[1:]), out)

    return fold_vmaps(flat)(jp.asarray(pred, bool), fallback, operands)


class PGFEnv:
    """A `PursuitEnv` with the PGF layer; see the module docstring.

    Args:
      env: the simulator.
      cfg: PGF layer configuration.
    """

    def __init__(self, env: PursuitEnv, cfg: PGFConfig = PGFConfig()):
        self.env = env
        self.cfg = cfg
        self._auto = AutoResetWrapper(env)
        n = env.n_pursuers
        self.shape = belief.grid_shape(env.cfg.arena_size, cfg.res)
        self.k = 2 * n if cfg.n_candidates is None else cfg.n_candidates
        self._gain_r = int(round(cfg.gain_radius / cfg.res))  # half-width (cells) of the `_gain` window
        self._window_cells = (2 * self._gain_r + 1) ** 2
        free = [layout.free_space_grid(env.bank.layout(i), 0.0, cfg.res) for i in range(env.n_layouts)]
        self._free = jp.asarray(np.stack(free))  # (layouts, h, w) true free cells, for coverage
        self._centres = frontier.cell_centres(*self.shape, cfg.res).reshape(*self.shape, 2)  # (h, w, 2) world xy

    @property
    def n_pursuers(self) -> int:
        return self.env.n_pursuers

    @property
    def observation_size(self) -> int:
        return observation.size(self.n_pursuers)

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def max_steps(self) -> int:
        """The episode limit T_max (control steps)."""
        return self.env.cfg.max_steps

    @property
    def action_scale(self) -> tuple[float, float]:
        """Largest |dtheta| (rad) and |dv| (m/s) per step: a policy's [-1, 1] action times this."""
        return (self.env.cfg.max_turn, self.env.cfg.max_accel)

    def free_mask(self, layout_index: jax.Array) -> Bool[Array, "h w"]:
        """Cells of the layout whose centre is not inside an obstacle (coverage denominator)."""
        return self._free[layout_index]

    # -- API -----------------------------------------------------------------------------------
    def reset(self, key: jax.Array, stage: jax.Array | int | None = None) -> PGFState:
        """A new episode at curriculum stage `stage` (default `cfg.stage`): its R_fov and evader
        speed become the env's runtime parameters."""
        stage = jp.int32(self.cfg.stage if stage is None else stage)
        es = self.env.reset(key, curriculum.stage(stage).env_params())
        return self._start(es, stage)

    def reset_to(self, layout_index, pose, key=None, stage: jax.Array | int | None = None) -> PGFState:
        """A scripted start (see `PursuitEnv.reset_to`)."""
        stage = jp.int32(self.cfg.stage if stage is None else stage)
        es = self.env.reset_to(layout_index, pose, key, curriculum.stage(stage).env_params())
        return self._start(es, stage)

    def with_stage(self, state: PGFState, stage: jax.Array | int) -> PGFState:
        """`state` moved to curriculum stage `stage` (runtime data: nothing recompiles)."""
        stage = jp.int32(stage)
        return state.replace(stage=stage, env=state.env.replace(params=curriculum.stage(stage).env_params()))

    def _start(self, es: State, stage: Int[Array, ""]) -> PGFState:
        tick = jp.int32(0)
        layer, _ = self._update(self._fresh(es), es, tick)
        n = self.n_pursuers
        zeros = jp.zeros((n,))
        info = {f"reward/{name}": zeros for name in reward.TERMS}
        info.update(coverage=self._coverage(layer, es), new_cells=jp.float32(0.0), pursuit=jp.float32(0.0),
                    acquired=jp.float32(0.0), exposed=zeros)
        return PGFState(env=es, layer=layer, stage=stage, tick=tick, obs=self._observe(layer, es), reward=zeros, info=info)

    def step(self, state: PGFState, action: Float[Array, "n 2"]) -> PGFState:
        """One control step of the simulator and the layer, with the step's reward."""
        n = self.n_pursuers
        action = jp.asarray(action, jp.float32)
        before = state.env
        nxt = self.env.advance(before, action)  # the episode's own next state (pre-reset)
        done = nxt.done
        es = self._auto.restart(nxt) if self.cfg.auto_reset else nxt
        es = self.env.observe(es)
        fresh = es.step == 0
        prev = jax.tree.map(lambda a, b: jp.where(fresh, a, b), self._fresh(es), state.layer)
        tick = state.tick + 1
        layer, seen = self._update(prev, es, tick)
        layer = layer.replace(prev_action=action)

        # reward of the transition before -> nxt
        old_xy, new_xy = before.pose[:n, :2], nxt.pose[:n, :2]
        field = jp.where(done, state.layer.field, layer.field)
        goal = jp.where(done, state.layer.plan_goal, layer.plan_goal)
        phi, phi_next, ok = self._potentials(field, goal, old_xy, new_xy)
        ok = ok & jp.where(done, state.layer.planned, layer.planned)
        new_cells = jp.sum(seen & ~state.layer.belief.observed[None], axis=(1, 2)).astype(jp.float32)
        new_cells = jp.where(done | fresh, 0.0, new_cells)
        h0 = state.layer.hfsm
        exploring = h0.mode == hfsm.EXPLORATION
        same_goal = jp.all(layer.hfsm.subgoal == h0.subgoal, axis=-1) & ~done
        progress = jp.linalg.norm(old_xy - h0.subgoal, axis=-1) - jp.linalg.norm(new_xy - h0.subgoal, axis=-1)
        if self.cfg.guidance == "none":  # Vanilla: no sub-goal reaches the learner, nor its progress reward
            progress = jp.zeros_like(progress)
        # the team acquires the target: some pursuer sees it where the team held no valid LKP before
        # the step (`reward.sighting`); a pursuer is exposed when the evader perceives it and the team
        # neither sees the target nor holds a valid LKP after it (`reward.exposure`)
        seen_now = jp.any(es.sensors.target_visible) & (not self.cfg.search_only)
        acquired = seen_now & ~h0.lkp_valid & ~done
        exposed = es.sensors.evader_sees[:n] & ~layer.hfsm.lkp_valid & ~done
        stage = curriculum.stage(state.stage)
        named = reward.terms(
            stage, self.cfg.reward,
            captured=nxt.terminated,
            episode_collisions=nxt.metrics.episode_collisions,
            collided=nxt.metrics.collisions > 0,
            speed=nxt.speed[:n],
            phi=jp.where(ok, phi, 0.0),
            phi_next=jp.where(ok, phi_next, 0.0),
            v_guide=astar.body_frame(nxt.pose[:n, 2], state.layer.guide_world),
            exploring=exploring,
            new_cells=new_cells,
            goal_progress=jp.where(same_goal, progress, 0.0),
            acquired=acquired,
            exposed=exposed,
        )
        if self.cfg.guidance == "none":
            named = {**named, "potential": jp.zeros((n,)), "align": jp.zeros((n,))}
        info = {f"reward/{k}": v for k, v in named.items()}
        info.update(
            coverage=self._coverage(layer, es),
            new_cells=jp.where(done | fresh, 0.0, jp.sum(layer.belief.observed & ~state.layer.belief.observed)).astype(jp.float32),
            pursuit=jp.mean((layer.hfsm.mode == hfsm.PURSUIT).astype(jp.float32)),
            acquired=acquired.astype(jp.float32),
            exposed=exposed.astype(jp.float32),
        )
        return PGFState(
            env=es, layer=layer, stage=state.stage, tick=tick, obs=self._observe(layer, es),
            reward=reward.total(named), info=info,
        )

    # -- the layer -----------------------------------------------------------------------------
    def _fresh(self, es: State) -> Layer:
        n = self.n_pursuers
        xy = es.pose[:n, :2]
        return Layer(
            belief=belief.init_belief(n, self.env.cfg.arena_size, self.cfg.res, odds=self.cfg.map_odds_hit > 0),
            hfsm=hfsm.init_hfsm(xy),
            field=jp.zeros((n, *self.shape), jp.float32),
            plan_goal=xy,
            # a fresh layer has no field yet: the first update plans for everyone
            plan_age=jp.full((n,), self.cfg.replan_every, jp.int32),
            path=jp.broadcast_to(xy[:, None], (n, self.cfg.path_cells + 1, 2)),
            waypoint=xy, v_guide=jp.zeros((n, 2)), guide_world=jp.zeros((n, 2)),
            distance=jp.zeros((n,)), reachable=jp.ones((n,), bool), planned=jp.zeros((n,), bool),
            prev_action=jp.zeros((n, 2)),
            search_age=jp.full(self.shape, SEARCH_AGE_CAP, jp.int32),
        )

    def _map_rays(self, es: State) -> Float[Array, "n r"]:
        """The rays that build the belief maps: `map_rays` static rays, or the 8 lidar rays."""
        cfg = self.cfg
        return es.sensors.wall_lidar if cfg.map_rays == 0 else self.env.static_rays(es.layout, es.pose, cfg.map_rays)

    def _sense(self, bel: belief.BeliefState, es: State) -> tuple[belief.BeliefState, Bool[Array, "n h w"]]:
        """The belief maps updated from the sensed state `es`, and the cells each FOV saw."""
        cfg, ecfg = self.cfg, self.env.cfg
        n = self.n_pursuers
        return belief.update(
            bel, es.pose[:n, :2], es.pose[:n, 2], self._map_rays(es), es.params.r_fov, cfg.fused,
            max_range=ecfg.lidar_range, decay=cfg.confidence_decay,
            fov_half_angle=ecfg.fov_half_angle, fov_free=cfg.fov_free, with_seen=True,
            odds_hit=cfg.map_odds_hit, odds_cap=cfg.map_odds_cap,
        )

    def _update(self, layer: Layer, es: State, tick: Int[Array, ""]) -> tuple[Layer, Bool[Array, "n h w"]]:
        """Sensing, memory, allocation, sub-FSM and planning at the (sensed) state `es`."""
        cfg, ecfg = self.cfg, self.env.cfg
        n = self.n_pursuers
        xy, heading = es.pose[:n, :2], es.pose[:n, 2]
        bel, seen = self._sense(layer.belief, es)
        age = jp.where(jp.any(seen, axis=0), 0, jp.minimum(layer.search_age + 1, SEARCH_AGE_CAP))
        visible = es.sensors.target_visible & (not cfg.search_only)
        h = hfsm.update_target_memory(layer.hfsm, xy, visible, es.pose[n, :2], cfg.hfsm)
        margin = layout.ROBOT_RADIUS  # led sub-goals stay inside the arena
        h = h.replace(subgoal=jp.clip(h.subgoal, margin, ecfg.arena_size - margin))
        # a goal the map has walled off is given up: Approach requests anew, Sweep ends
        exploring = h.mode == hfsm.EXPLORATION
        lost = exploring & ~layer.reachable & layer.planned & (layer.plan_age == 0)
        h = h.replace(phase=jp.where(lost, hfsm.ASSIGN, h.phase))
        locked = (h.mode == hfsm.EXPLORATION) & (h.phase != hfsm.ASSIGN)
        requesting = h.requesting
        if cfg.tick_allocation:
            # requests are served on the replanning ticks, like the plans they feed: under vmap
            # the allocator then runs on one step in k (see `_gated`)
            requesting = requesting & (tick % cfg.replan_every == 0)
        goals, got = _gated(
            jp.any(requesting), self._allocate, (h.explore_goal, jp.zeros_like(requesting)),
            (bel, age, xy, heading, requesting, h.explore_goal, locked), cfg.compact_allocation,
        )
        sweep_goal, sweep_left = self._sweep_target(bel, age, xy, h.explore_goal, layer.hfsm)
        h = hfsm.update_exploration(h, xy, goals, got, ~sweep_left, cfg.hfsm)
        sweeping = (h.mode == hfsm.EXPLORATION) & (h.phase == hfsm.SWEEP)
        waiting = (h.mode == hfsm.EXPLORATION) & (h.phase == hfsm.ASSIGN)  # nothing granted
        subgoal = jp.where(sweeping[:, None], sweep_goal, h.subgoal)
        h = h.replace(subgoal=jp.where(waiting[:, None], xy, subgoal))
        layer = layer.replace(belief=bel, hfsm=h, search_age=age)
        return self._plan(layer, xy, heading, tick), seen

    def _candidates(self, bel: belief.BeliefState, age, owned_goals, owned) -> Bool[Array, "h w"]:
        """Sub-goal candidates: the team map's frontier cells not reserved by a teammate's locked
        goal (within `lock_radius`), and with `min_gain` only the informative ones (`_gain`); with
        `search_memory`, when fewer than N frontier cells are informative the informative known-free
        cells join them (re-search); when still fewer than N are informative, the whole frontier;
        when fewer are left than there are agents (the map is known but the evader keeps moving),
        the known-free cells the team has not sensed recently join."""
        cfg = self.cfg
        n = self.n_pursuers
        reserved = frontier.reserved_cells(self.shape, cfg.res, owned_goals, owned, cfg.lock_radius)
        front = frontier.frontier_mask(bel.team) & ~reserved
        free = (bel.team == belief.FREE) & ~reserved
        if cfg.min_gain > 0:
            rich = self._rich(bel, age)
            informative = front & rich
            if cfg.search_memory > 0:
                informative = jp.where(jp.sum(informative) >= n, informative, informative | (free & rich))
            front = jp.where(jp.sum(informative) >= n, informative, front)
        confidence = jp.max(bel.confidence, axis=0)
        # the least recently sensed cells, at least those below `stale_confidence`
        least = jp.min(jp.where(free, confidence, jp.inf))
        stale = free & (confidence < jp.maximum(cfg.stale_confidence, least + 0.1))
        return front | (stale & (jp.sum(front) < n))

    def _unsearched(self, bel: belief.BeliefState, age: Int[Array, "h w"]) -> Bool[Array, "h w"]:
        """Cells a visit could still search: never in an FOV, or (with `search_memory`) not for
        `search_memory` steps."""
        if self.cfg.search_memory > 0:
            return (~bel.observed) | (age >= self.cfg.search_memory)
        return ~bel.observed

    def _gain(self, bel: belief.BeliefState, age: Int[Array, "h w"]) -> Float[Array, "h w"]:
        """Per cell, the fraction of the cells of the (2r+1)^2 window around it (r = `gain_radius`
        in cells; cells outside the arena count as closed) that are unsearched (`_unsearched`) and
        not found occupied by any ray: what a visit there could still add. Counted exactly in
        int32 (a summed-area table), so the `min_gain` threshold never depends on a device's float
        rounding."""
        return self._open_count(bel, age) / self._window_cells

    def _rich(self, bel: belief.BeliefState, age: Int[Array, "h w"]) -> Bool[Array, "h w"]:
        """Cells whose `_gain` reaches `min_gain`: the integer count against the threshold in cells
        (1e-4 cell of slack for fractions like k / cells)."""
        return self._open_count(bel, age) >= self.cfg.min_gain * self._window_cells - 1e-4

    def _open_count(self, bel: belief.BeliefState, age: Int[Array, "h w"]) -> Int[Array, "h w"]:
        r = self._gain_r
        open_ = (self._unsearched(bel, age) & (bel.team != belief.OCCUPIED)).astype(jp.int32)
        table = jp.pad(jp.cumsum(jp.cumsum(jp.pad(open_, r), axis=0), axis=1), ((1, 0), (1, 0)))
        h, w = open_.shape
        d = 2 * r + 1
        return table[d:d + h, d:d + w] - table[:h, d:d + w] - table[d:d + h, :w] + table[:h, :w]

    def _allocate(self, bel, age, xy, heading, requesting, locked_goals, locked):
        cfg = self.cfg
        cand = self._candidates(bel, age, locked_goals, locked & ~requesting)
        if cfg.allocator == "dfa":
            return frontier.allocate(
                bel.team, cfg.res, xy, heading, requesting, locked_goals, locked, self.k,
                self.env.cfg.pursuer_v_max, cfg.w_angle, cfg.suppression, cfg.lock_radius,
                frontier=cand, assigner=cfg.assigner,
            )
        # greedy: every requester takes its nearest candidate cell, no coordination
        nearest, any_left = self._nearest(jp.broadcast_to(cand, (xy.shape[0], *self.shape)), xy)
        got = requesting & any_left
        return jp.where(got[:, None], nearest, locked_goals), got

    def _nearest(self, cand: Bool[Array, "n h w"], xy: Float[Array, "n 2"]):
        """Per agent, the centre of its nearest `cand` cell, and whether it has any."""
        centres = self._centres.reshape(-1, 2)
        flat = cand.reshape(xy.shape[0], -1)
        d2 = sq_distance_to_centres(xy, self.shape, self.cfg.res).reshape(xy.shape[0], -1)
        return centres[jp.argmin(jp.where(flat, d2, jp.inf), axis=-1)], jp.any(flat, axis=-1)

    def _sweep_target(self, bel, age, xy, goal, prev: hfsm.HFSMState):
        """Greedy Local Sweep: the nearest cell within `sweep_radius` of the locked goal that a ray
        has shown free, away from the obstacles found (not within `sweep_clearance` cells of an
        occupied one), and that is unsearched (`_unsearched`); kept until it is searched. Also returns
        whether any such cell is left. (Unobserved cells of unknown occupancy are not swept: they
        include the insides of obstacles; cells hugging obstacles made the sweeping robots scrape
        along them.)"""
        cfg = self.cfg
        clear = ~_grow(bel.team == belief.OCCUPIED, cfg.sweep_clearance)
        left = self._unsearched(bel, age) & (bel.team == belief.FREE) & clear
        near_goal = sq_distance_to_centres(goal, self.shape, cfg.res) < cfg.sweep_radius**2
        nearest, any_left = self._nearest(left[None] & near_goal, xy)
        was = (prev.mode == hfsm.EXPLORATION) & (prev.phase == hfsm.SWEEP)
        c = cell_of(prev.subgoal, cfg.res, self.shape)
        keep = was & left[c[:, 0], c[:, 1]]
        return jp.where(keep[:, None], prev.subgoal, nearest), any_left | keep

    def _blocked(self, layer: Layer, xy, goal) -> Bool[Array, "n h w"]:
        """Planning occupancy per agent: its map's occupied cells, its own cell and its goal cell
        cleared (unknown counts as free)."""
        blocked = _grow(layer.belief.belief == belief.OCCUPIED, self.cfg.inflate)
        rows = jp.arange(xy.shape[0])
        own, g = cell_of(xy, self.cfg.res, self.shape), cell_of(goal, self.cfg.res, self.shape)
        blocked = blocked.at[rows, own[:, 0], own[:, 1]].set(False)
        return blocked.at[rows, g[:, 0], g[:, 1]].set(False)

    def _plan(self, layer: Layer, xy, heading, tick: Int[Array, ""]) -> Layer:
        cfg = self.cfg
        n = xy.shape[0]
        goal = layer.hfsm.subgoal
        if cfg.guidance != "astar":
            direction = astar.unit_vector(goal - xy)
            dist = jp.linalg.norm(goal - xy, axis=-1)
            if cfg.guidance == "none":
                direction, dist = jp.zeros_like(direction), jp.zeros_like(dist)
            return layer.replace(
                plan_goal=goal, plan_age=jp.zeros((n,), jp.int32),
                path=_straight(xy, goal, layer.path.shape[1]),
                waypoint=goal, v_guide=astar.body_frame(heading, direction), guide_world=direction,
                distance=dist, reachable=jp.ones((n,), bool), planned=jp.ones((n,), bool),
            )
        goal_cell = cell_of(goal, cfg.res, self.shape)
        if cfg.sync_replan:
            need = jp.broadcast_to(tick % cfg.replan_every == 0, (n,))
        else:
            moved = jp.any(goal_cell != cell_of(layer.plan_goal, cfg.res, self.shape), axis=-1)
            need = moved | (layer.plan_age + 1 >= cfg.replan_every) | ~layer.planned
        plan_goal = jp.where(need[:, None], goal, layer.plan_goal)
        blocked = self._blocked(layer, xy, plan_goal)
        new = jax.vmap(
            lambda b, c, a: astar.distance_field(b, c, cfg.res, a, cfg.field_kernel, cfg.field_compact)
        )(blocked, goal_cell, need)
        field = jp.where(need[:, None, None], new, layer.field)
        planned = layer.planned | need
        # the path is read off the cached field each step, from where the agent is now
        own = cell_of(xy, cfg.res, self.shape)
        cells = jax.vmap(lambda f, b, s: astar.descent_path(f, b, s, cfg.res, cfg.path_cells))(field, blocked, own)
        path = jax.vmap(lambda f, c, g: astar.path_points(f, c, cfg.res, g))(field, cells, plan_goal)
        w_star = jax.vmap(lambda f, c, p, g: astar.lookahead_point(f, c, p, cfg.res, cfg.lookahead, g))(
            field, cells, xy, plan_goal
        )
        dist = field[jp.arange(n), own[:, 0], own[:, 1]]
        reachable = planned & (dist < astar.UNREACHABLE)
        # the straight line to the current sub-goal, which several cases below take
        goal_dir, goal_dist = astar.unit_vector(goal - xy), astar.euclidean_distance(xy, goal)
        goal_path = _straight(xy, goal, path.shape[1])
        # no path (goal walled off in the map, or the agent's cell was blocked at plan time), or no
        # plan yet (a fresh episode before the next tick): head straight for the goal
        straight = astar.unit_vector(plan_goal - xy) if cfg.sync_replan else goal_dir
        direction = jp.where(reachable[:, None], astar.unit_vector(w_star - xy), jp.where(planned[:, None], straight, goal_dir))
        # close pursuit of a target seen this step: straight at the current (led) sub-goal, since
        # the latched plan lags a target that moves 0.26 m per step
        h = layer.hfsm
        close = (h.mode == hfsm.PURSUIT) & (h.lkp_age == 0) & (goal_dist < cfg.direct_radius)
        direction = jp.where(close[:, None], goal_dir, direction)
        euclid = astar.euclidean_distance(xy, jp.where(planned[:, None], plan_goal, goal))
        waypoint = jp.where(reachable[:, None], w_star, jp.where(planned[:, None], plan_goal, goal))
        distance = jp.where(reachable, dist, euclid)
        path = jp.where(planned[:, None, None], path, goal_path)
        if cfg.line_of_sight:
            # where the map shows nothing between the agent and its current sub-goal, the straight
            # line is the shortest path: take it, not the 8-connected field's (up to 22.5 deg and
            # 8% off in the open; it also still leads to the last tick's goal)
            clear = jax.vmap(lambda b, a, g: astar.line_clear(b, a, g, cfg.res))(blocked, xy, goal)
            direction = jp.where(clear[:, None], goal_dir, direction)
            waypoint = jp.where(clear[:, None], goal, waypoint)
            distance = jp.where(clear, goal_dist, distance)
            path = jp.where(clear[:, None, None], goal_path, path)
            reachable = reachable | clear
        return layer.replace(
            field=field, plan_goal=jp.where(planned[:, None], plan_goal, goal),
            plan_age=jp.where(need, 0, layer.plan_age + 1), path=path,
            waypoint=waypoint, v_guide=astar.body_frame(heading, direction), guide_world=direction,
            distance=distance, reachable=reachable | ~planned, planned=planned,
        )

    def _potentials(self, field, goal, old_xy, new_xy):
        """Phi at the old and new positions for sub-goal `goal` (A*: its distance `field`), and
        whether both are finite."""
        cfg = self.cfg
        n = old_xy.shape[0]
        if cfg.guidance == "none":
            z = jp.zeros((n,))
            return z, z, jp.ones((n,), bool)
        if cfg.guidance == "euclidean":
            d0, d1 = astar.euclidean_distance(old_xy, goal), astar.euclidean_distance(new_xy, goal)
            return reward.potential(d0, cfg.reward), reward.potential(d1, cfg.reward), jp.ones((n,), bool)
        if cfg.reward.potential_at == "point":
            d0, d1 = (jax.vmap(lambda f, p: astar.point_distance(f, p, cfg.res))(field, xy) for xy in (old_xy, new_xy))
        else:
            rows = jp.arange(n)
            c0, c1 = cell_of(old_xy, cfg.res, self.shape), cell_of(new_xy, cfg.res, self.shape)
            d0 = field[rows, c0[:, 0], c0[:, 1]]
            d1 = field[rows, c1[:, 0], c1[:, 1]]
        ok = (d0 < astar.UNREACHABLE) & (d1 < astar.UNREACHABLE)
        return reward.potential(d0, cfg.reward), reward.potential(d1, cfg.reward), ok

    def _coverage(self, layer: Layer, es: State) -> Float[Array, ""]:
        return belief.coverage(layer.belief, self.free_mask(es.layout))

    # -- observation ---------------------------------------------------------------------------
    def _observe(self, layer: Layer, es: State) -> Float[Array, "n obs"]:
        cfg, ecfg = self.cfg, self.env.cfg
        n = self.n_pursuers
        xy, heading = es.pose[:n, :2], es.pose[:n, 2]
        h = layer.hfsm
        scale = observation.RANGE
        lkp_rel = jp.where(h.lkp_valid, 1.0, 0.0) * astar.body_frame(heading, (h.lkp[None] - xy) / scale)
        visible = es.sensors.target_visible
        target_rel = jp.where(visible[:, None], astar.body_frame(heading, (es.pose[n, :2][None] - xy) / scale), 0.0)
        guided = cfg.guidance != "none"
        subgoal = astar.body_frame(heading, (h.subgoal - xy) / scale) if guided else jp.zeros((n, 2))
        dist = jp.minimum(layer.distance / scale, 5.0) if guided else jp.zeros((n,))
        phase = jax.nn.one_hot(h.phase, 3) if guided else jp.zeros((n, 3))
        patches = jax.vmap(lambda b, p: belief.local_patch(b, p, cfg.res))(layer.belief.belief, xy)
        lkp_age = jp.where(h.lkp_valid, h.lkp_age / cfg.hfsm.lkp_expiry, 1.0)
        limits = jp.array([ecfg.max_turn, ecfg.max_accel])
        parts = {
            "position": xy / ecfg.arena_size,
            "velocity": jp.stack([es.speed[:n] / ecfg.pursuer_v_max, jp.zeros((n,))], axis=-1),
            "heading": jp.stack([jp.cos(heading), jp.sin(heading)], axis=-1),
            "wall_lidar": es.sensors.wall_lidar / scale,
            "mate_lidar": es.sensors.mate_lidar / scale,
            "v_guide": layer.v_guide if guided else jp.zeros((n, 2)),
            "lkp": lkp_rel,
            "patch": patches,
            "agent_id": jp.eye(n),
            "lkp_valid": jp.broadcast_to(h.lkp_valid.astype(jp.float32), (n, 1)),
            "lkp_age": jp.broadcast_to(jp.asarray(lkp_age, jp.float32), (n, 1)),
            "target_visible": visible.astype(jp.float32)[:, None],
            "target": target_rel,
            "mode": jax.nn.one_hot(h.mode, 2),
            "phase": phase,
            "subgoal": subgoal,
            "astar_distance": dist[:, None],
            "prev_action": layer.prev_action / limits,
        }
        return observation.build(parts, n)


__all__ = [
    "ALLOCATORS", "GUIDANCE", "Layer", "PGFConfig", "PGFEnv", "PGFState",
    "make_pgf_config",
]
