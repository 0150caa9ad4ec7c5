"""Offscreen pictures of episodes: GL backend, rollout traces, frames with overlays, video, figures.

Frames are rendered after the jitted rollout, never inside it (as MuJoCo Playground does): the
`lax.scan` of `make_rollout` stores what a picture needs in a `Trace` (poses, lidar, detections
and, when the rollout runs through the guidance layer, sub-goals, A* paths and the confidence map);
on the host `EpisodeRenderer` writes each step's poses into an `MjData` of the layout's MuJoCo C
model, runs `mj_forward`, and renders it with `mujoco.Renderer`, adding the overlays as geoms of the
`MjvScene`.

GL backend: MuJoCo reads `MUJOCO_GL` once, when `mujoco` is imported, so this module imports
`mujoco` only through `select_backend` (called by every function that renders). It keeps
`MUJOCO_GL` when set; otherwise it tries EGL (headless; Mesa's software EGL on CPU machines), then
OSMesa, and says which one it picked. A CLI that also imports `pgf_mjx.sim.env` (which imports
`mujoco`) calls `select_backend()` first.

Conventions: world metres; pursuers are robots 0..N-1 and the evader robot N (as in `State.pose`);
images are (height, width, 3) uint8.
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator, Sequence

import jax
import jax.numpy as jp
import numpy as np
from flax import struct
from jaxtyping import Array, Bool, Float, Int

if TYPE_CHECKING:
    import mujoco
    from matplotlib.figure import Figure

    from pgf_mjx.sim.env import PursuitEnv

# -- GL backend ----------------------------------------------------------------------------------

BACKENDS = ("egl", "osmesa")  # tried in this order when MUJOCO_GL is unset
_INSTALL_HINTS = {
    "egl": "EGL: `apt-get install -y libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri` (Mesa's software "
    "EGL on CPU machines; NVIDIA's driver provides libEGL_nvidia on GPU machines)",
    "osmesa": "OSMesa: `apt-get install -y libosmesa6`",
    "glfw": "GLFW: a display (DISPLAY set) and `pip install glfw`",
}
_selected: str | None = None


def _bound_backend(mujoco_module: Any) -> str | None:
    """The backend the imported `mujoco` bound its `GLContext` to, or None if it has none."""
    ctx = getattr(mujoco_module, "GLContext", None)
    if ctx is None:
        return None
    module = getattr(ctx, "__module__", "")
    for name in ("egl", "osmesa", "glfw", "cgl"):
        if module == f"mujoco.{name}":
            return name
    return None


def _probe_here(mujoco_module: Any) -> None:
    """Creates and frees a tiny context with the imported `mujoco`'s GLContext (raises on failure)."""
    ctx = mujoco_module.GLContext(8, 8)
    try:
        ctx.make_current()
    finally:
        ctx.free()


def _probe_subprocess(backend: str) -> str | None:
    """Tries `backend` in a fresh interpreter (a failed GL platform cannot be undone in this one).

    Returns None when it works, else the error's last line.
    """
    code = (
        f"from mujoco.{backend} import GLContext\n"
        "c = GLContext(8, 8)\nc.make_current()\nc.free()\n"
    )
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
        )
    except subprocess.TimeoutExpired:
        return "timed out creating a context"
    if proc.returncode == 0:
        return None
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit status {proc.returncode}"


def _matching_pyopengl(backend: str) -> None:
    """Sets PYOPENGL_PLATFORM to match MUJOCO_GL (PyOpenGL fixes its platform on first import)."""
    if backend not in BACKENDS:
        return
    current = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if current and current != backend:
        raise ValueError(
            f"PYOPENGL_PLATFORM={current!r} does not match MUJOCO_GL={backend!r}: unset "
            f"PYOPENGL_PLATFORM or set it to {backend!r}"
        )
    os.environ["PYOPENGL_PLATFORM"] = backend


def select_backend(verbose: bool = True) -> str:
    """Chooses the offscreen OpenGL backend once per process and returns its name.

    Order: the backend `mujoco` is already bound to (if it was imported), else `MUJOCO_GL` if set,
    else the first of `BACKENDS` that creates a context. `PYOPENGL_PLATFORM` is set to match.

    Args:
      verbose: print the choice (and why) to stderr.

    Raises:
      RuntimeError: no backend works; the message says what to install.
      ValueError: `MUJOCO_GL` and `PYOPENGL_PLATFORM` disagree.
    """
    global _selected
    if _selected is not None:
        return _selected
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if "mujoco" in sys.modules:
        import mujoco

        bound = _bound_backend(mujoco)
        if bound is None:
            raise RuntimeError(
                f"mujoco was imported with MUJOCO_GL={requested or '(unset)'} and has no usable GL "
                "context; set MUJOCO_GL=egl (or osmesa) before Python starts, or call "
                "pgf_mjx.viz.render.select_backend() before anything imports mujoco. "
                + "; ".join(_INSTALL_HINTS.values())
            )
        reason = "mujoco was already imported with it"
    elif requested:
        _matching_pyopengl(requested)
        try:
            import mujoco
        except Exception as err:  # a missing GL library fails mujoco's own import (not ImportError)
            raise RuntimeError(
                f"importing mujoco with MUJOCO_GL={requested!r} failed ({type(err).__name__}: {err}): "
                f"{_INSTALL_HINTS.get(requested, 'use egl or osmesa')}, or unset MUJOCO_GL to let "
                "pgf_mjx.viz.render pick a backend that works"
            ) from err

        bound = _bound_backend(mujoco)
        if bound is None:
            raise RuntimeError(
                f"MUJOCO_GL={requested!r} gives mujoco no GL context: "
                f"{_INSTALL_HINTS.get(requested, 'use egl or osmesa')}"
            )
        reason = "MUJOCO_GL is set"
    else:
        errors = {}
        for backend in BACKENDS:
            err = _probe_subprocess(backend)
            if err is None:
                break
            errors[backend] = err
        else:
            tried = "; ".join(f"{b}: {e}" for b, e in errors.items())
            raise RuntimeError(
                f"no offscreen OpenGL backend works here ({tried}). Install one: "
                f"{_INSTALL_HINTS['egl']}; or {_INSTALL_HINTS['osmesa']}. Then run again (or set "
                "MUJOCO_GL to the one you installed)."
            )
        os.environ["MUJOCO_GL"] = backend
        _matching_pyopengl(backend)
        import mujoco

        bound = _bound_backend(mujoco)
        skipped = "".join(f"; {b} failed: {e}" for b, e in errors.items())
        reason = f"MUJOCO_GL unset, first that works of {', '.join(BACKENDS)}{skipped}"
    try:
        _probe_here(mujoco)
    except Exception as err:  # the GL libraries raise assorted types (OSError, GLError, ImportError)
        raise RuntimeError(
            f"the {bound} GL backend cannot create a context ({type(err).__name__}: {err}). "
            f"{_INSTALL_HINTS.get(bound, '')}"
        ) from err
    if verbose:
        print(f"pgf_mjx.viz.render: offscreen GL backend {bound} ({reason})", file=sys.stderr)
    _selected = bound
    return bound


def _mujoco() -> Any:
    """`mujoco`, imported after the GL backend is chosen."""
    select_backend()
    import mujoco

    return mujoco


# -- rollout trace -------------------------------------------------------------------------------


@struct.dataclass
class Trace:
    """What the pictures of an episode need, stored by the jitted rollout.

    Time axis t = steps + 1: the reset state, then the state after each step. After the episode
    ends (capture or time limit) the state is frozen, so the last entries repeat the final state.
    Guidance fields are None when the rollout had no guidance layer. Under `vmap` every array
    gains a leading batch axis.

    Attributes:
      pose: (t, n + 1, 3) [x, y, theta] per robot, evader last.
      wall_lidar: (t, n, 8) wall lidar ranges, metres; ray k at body angle 2 pi k / 8.
      target_visible: (t, n) evader inside the pursuer's FOV and line of sight.
      terminated: (t,) captured on (or before, once frozen) this step.
      done: (t,) the episode has ended at this step.
      layout: () index into the env's layout bank.
      r_fov: () target-detection radius, metres.
      subgoal: (t, n, 2) HFSM sub-goals (world xy).
      mode: (t, n) HFSM mode, 0 Pursuit, 1 Exploration.
      path: (t, n, p, 2) A* path points (world xy); non-finite points are not drawn.
      waypoint: (t, n, 2) A* waypoints.
      confidence: (n, h, w) confidence grids at the last recorded state (the capture step when
        the episode was captured), rows = y index.
      team_belief: (h, w) int8 fused belief (-1 unknown, 0 free, 1 occupied), same time.
      belief_res: grid cell side, metres (static).
    """

    pose: Float[Array, "t r 3"]
    wall_lidar: Float[Array, "t n 8"]
    target_visible: Bool[Array, "t n"]
    terminated: Bool[Array, " t"]
    done: Bool[Array, " t"]
    layout: Int[Array, ""]
    r_fov: Float[Array, ""]
    subgoal: Float[Array, "t n 2"] | None = None
    mode: Int[Array, "t n"] | None = None
    path: Float[Array, "t n p 2"] | None = None
    waypoint: Float[Array, "t n 2"] | None = None
    confidence: Float[Array, "n h w"] | None = None
    team_belief: Int[Array, "h w"] | None = None
    belief_res: float | None = struct.field(pytree_node=False, default=None)

    @property
    def n_pursuers(self) -> int:
        return int(self.wall_lidar.shape[-2])

    def length(self) -> int:
        """Control steps the (unbatched) episode took: up to capture / time limit, or all recorded."""
        done = np.asarray(self.done)
        if done.ndim != 1:
            raise ValueError(f"length() needs an unbatched trace; this one has done of shape {done.shape}")
        ended = np.flatnonzero(done)
        return int(ended[0]) if len(ended) else len(done) - 1

    def capture_step(self) -> int | None:
        """The step on which the evader was captured, None if it was not."""
        term = np.flatnonzero(np.asarray(self.terminated))
        return int(term[0]) if len(term) else None

    def episode(self, b: int) -> "Trace":
        """Episode `b` of a batched trace (from `record_batch`)."""
        return jax.tree.map(lambda a: a[b], self)

    @property
    def batch_size(self) -> int | None:
        """Leading batch size of a batched trace, None for one episode."""
        return None if np.ndim(self.layout) == 0 else int(np.shape(self.layout)[0])


Policy = Callable[[Any], Array]  # state -> (n, 2) action [dtheta, dv]


@dataclasses.dataclass(frozen=True)
class Controller:
    """A controller with a carry (`pgf_mjx.sim.rollout`): `act(carry, state) -> (carry, action)` from
    `init(state)`, e.g. a recurrent policy's hidden state. A plain `Policy` has no carry."""

    act: Callable[[Any, Any], tuple[Any, Array]]
    init: Callable[[Any], Any] = lambda state: None


def as_controller(policy: "Policy | Controller") -> Controller:
    return policy if isinstance(policy, Controller) else Controller(lambda carry, state: (carry, policy(state)))


def policy_controller(policy: Any, n_pursuers: int) -> Controller:
    """A trained `checkpoint.Policy` on one episode: its GRU state is the carry (held once the episode ends)."""

    def act(h, state):
        h2, action = policy.step(h, state.obs)
        return jp.where(state.done, h, h2), action

    return Controller(act, lambda state: policy.init(n_pursuers))


def _env_state(state: Any) -> Any:
    """The simulator `State` inside `state` (itself, or `.env` of a guidance-layer state)."""
    return state.env if hasattr(state, "env") and hasattr(state.env, "pose") else state


def base_env(env: Any) -> "PursuitEnv":
    """The `PursuitEnv` under `env` (itself, or `.env` of a wrapper such as the guidance layer)."""
    inner = env
    for _ in range(8):
        if hasattr(inner, "host_model") and hasattr(inner, "bank"):
            return inner
        inner = getattr(inner, "env", None)
        if inner is None:
            break
    raise ValueError(
        f"{type(env).__name__} is not a PursuitEnv and wraps none (no .env with host_model and bank)"
    )


def _step_fields(state: Any) -> dict[str, Any]:
    """Per-step entries of the trace from one (env or guidance-layer) state."""
    s = _env_state(state)
    hfsm = getattr(state, "hfsm", None)
    return {
        "pose": s.pose,
        "wall_lidar": s.sensors.wall_lidar,
        "target_visible": s.sensors.target_visible,
        "terminated": s.terminated,
        "done": s.done,
        "subgoal": None if hfsm is None else hfsm.subgoal,
        "mode": None if hfsm is None else hfsm.mode,
        "path": getattr(state, "path", None),
        "waypoint": getattr(state, "waypoint", None),
    }


def make_rollout(env: Any, policy: "Policy | Controller", steps: int) -> Callable[[jax.Array], Trace]:
    """A pure function `key -> Trace` of one episode of `steps` control steps (jit/vmap it).

    Args:
      env: a `PursuitEnv`, or any env with `reset(key)` and `step(state, action)` whose state is
        the simulator `State` or holds it as `.env` (the guidance layer's `PGFState`, whose
        `.hfsm`, `.path`, `.waypoint` and `.belief` then fill the trace's guidance fields).
      policy: state -> (n, 2) action, or a `Controller`; traced inside the scan.
      steps: control steps to record (the state freezes once the episode ends).
    """
    limit = base_env(env).cfg.max_steps
    if not isinstance(steps, (int, np.integer)) or not 1 <= steps <= limit:
        raise ValueError(f"steps must be an int in [1, {limit}] (the env's max_steps), got {steps!r}")
    steps = int(steps)

    from pgf_mjx.sim.rollout import rollout as run_episode

    ctl = as_controller(policy)

    def rollout(key: jax.Array) -> Trace:
        state = env.reset(key)
        # finished episodes stay finished (no auto-reset): the capture picture stays on screen
        last, _, per_step = run_episode(env.step, ctl.act, state, steps, ctl.init(state),
                                        lambda s, a, nxt: _step_fields(nxt))
        first = _step_fields(state)
        fields = jax.tree.map(lambda a, b: jp.concatenate([a[None], b]), first, per_step)
        s = _env_state(last)
        belief = getattr(last, "belief", None)
        return Trace(
            **fields,
            layout=s.layout,
            r_fov=s.params.r_fov,
            confidence=None if belief is None else belief.confidence,
            team_belief=None if belief is None else belief.team,
            belief_res=None if belief is None else getattr(belief, "res", None),
        )

    return rollout


def record(env: Any, policy: "Policy | Controller", key: jax.Array, steps: int) -> Trace:
    """One jitted episode rollout, returned on the host (NumPy arrays). See `make_rollout`."""
    return jax.device_get(jax.jit(make_rollout(env, policy, steps))(key))


def record_batch(env: Any, policy: "Policy | Controller", keys: jax.Array, steps: int) -> Trace:
    """A batch of episodes (one per key, `jit(vmap)`), returned on the host with a leading batch
    axis; `trace.episode(b)` picks one."""
    keys = jp.asarray(keys)
    if keys.ndim != 2:
        raise ValueError(f"keys must be a batch of PRNG keys of shape (B, 2), got shape {keys.shape}")
    return jax.device_get(jax.jit(jax.vmap(make_rollout(env, policy, steps)))(keys))


def episode_env(size: int, layout_index: int = 0, family: str = "dense") -> Any:
    """The `PursuitEnv` of one episode for the CLIs: the fixed 10x10 map (`size` 10), or evaluation
    layout `layout_index` of the 15/20 m layout `family` (`layout.eval_layouts`)."""
    from pgf_mjx.sim import layout
    from pgf_mjx.sim.config import arena_config
    from pgf_mjx.sim.env import PursuitEnv

    layouts = None if size == 10 else [layout.eval_layouts(float(size), layout_index + 1, family)[layout_index]]
    return PursuitEnv(arena_config(size, n_layouts=1, layout_family=family), layouts=layouts)


def make_policy(env: Any, controller: str = "search", checkpoint: str | os.PathLike | None = None,
                layer: str | None = None) -> tuple[Any, "Policy | Controller"]:
    """The env to roll out and the policy of a named controller, for the CLIs.

    Args:
      env: a `PursuitEnv`.
      controller: "search" (the reactive scripted searcher, `pgf_mjx.sim.scripted.search_action`) or
        "pid" (the guidance layer's PID rule controller on `pgf_mjx.guidance.pgf.PGFEnv`).
      checkpoint: a trained policy folder (policy.msgpack + policy.json, e.g. checkpoints/pgf_mappo);
        given, it replaces `controller` and runs on the guidance layer with the switches it was
        trained with (deterministic actions, `policy_controller`).
      layer: "current" runs a policy of an earlier guidance layer on today's (`--layer current`).

    Returns:
      (rollout env, policy): the rollout env is `env`, or the guidance-layer env wrapping it.

    Raises:
      ValueError: unknown controller, or no policy at `checkpoint`.
      RuntimeError: "pid" without the guidance layer in this checkout.
    """
    if checkpoint is not None:
        from pgf_mjx.learn import checkpoint as ckpt
        from pgf_mjx.guidance import pgf

        try:
            policy = ckpt.load_policy(checkpoint)
        except FileNotFoundError as err:
            raise ValueError(str(err)) from err
        pgf_env = pgf.PGFEnv(env, pgf.make_pgf_config(**policy.layer_switches(layer == "current")))
        if pgf_env.observation_size != policy.mean.shape[0]:
            raise ValueError(f"the policy takes {policy.mean.shape[0]} observations, the env gives {pgf_env.observation_size}")
        return pgf_env, policy_controller(policy, pgf_env.n_pursuers)
    if controller == "search":
        from pgf_mjx.sim import scripted

        return env, lambda state: scripted.search_action(env, state)
    if controller == "pid":
        try:
            from pgf_mjx.guidance import pgf, pid
        except ImportError as err:
            raise RuntimeError(
                "--controller pid needs the guidance layer (pgf_mjx/guidance/pgf.py with PGFEnv, "
                f"pgf_mjx/guidance/pid.py with pid_action), which this checkout does not have yet ({err}); "
                "use --controller search"
            ) from err
        pgf_env = pgf.PGFEnv(env)
        return pgf_env, lambda state: pid.pid_action(pgf_env, state)
    raise ValueError(f"controller must be 'search' or 'pid', got {controller!r}")


# -- frames --------------------------------------------------------------------------------------

CAMERAS = ("top", "chase", "both")
# per-pursuer overlay colours (RGB); the robots themselves keep the model's materials
PURSUER_COLOURS = np.array([
    [0.10, 0.45, 0.95], [0.95, 0.55, 0.05], [0.15, 0.70, 0.25], [0.60, 0.30, 0.80],
    [0.05, 0.70, 0.75], [0.85, 0.25, 0.60], [0.45, 0.45, 0.10], [0.35, 0.35, 0.35],
])
EVADER_COLOUR = np.array([0.88, 0.18, 0.15])
CAPTURE_COLOUR = np.array([1.0, 0.85, 0.1])
LIDAR_COLOUR = np.array([0.9, 0.1, 0.1])
OVERLAY_Z = 0.02  # overlays on the floor sit just above it


def pursuer_colour(i: int) -> np.ndarray:
    """RGB overlay colour of pursuer `i`."""
    return PURSUER_COLOURS[i % len(PURSUER_COLOURS)]


@dataclasses.dataclass(frozen=True)
class Overlays:
    """Which overlays `EpisodeRenderer` draws into the scene.

    Attributes:
      fov: target-detection discs (or sectors, when `fov_half_angle` < pi) of radius R_fov per
        pursuer, stronger while the pursuer sees the evader.
      lidar: the 8 wall-lidar rays per pursuer, at their measured length.
      trails: each robot's path so far (`trail_steps` most recent steps; None: all).
      guidance: A* paths, waypoints and sub-goals (colour by HFSM mode) when the trace has them.
      capture: a ring of the capture radius and a beacon at the evader from the capture step on.
    """

    fov: bool = True
    lidar: bool = True
    trails: bool = True
    trail_steps: int | None = None
    guidance: bool = True
    capture: bool = True

    @classmethod
    def none(cls) -> "Overlays":
        return cls(fov=False, lidar=False, trails=False, guidance=False, capture=False)


def smoothed_heading(theta: np.ndarray, alpha: float = 0.25) -> np.ndarray:
    """Exponentially smoothed, unwrapped heading sequence (t,), for a steady chase camera."""
    unwrapped = np.unwrap(np.asarray(theta, dtype=np.float64))
    out = np.empty_like(unwrapped)
    acc = unwrapped[0]
    for k, value in enumerate(unwrapped):
        acc += alpha * (value - acc)
        out[k] = acc
    return out


class EpisodeRenderer:
    """Renders frames of `Trace`s of one env (any of its layouts) with `mujoco.Renderer`.

    Args:
      env: the `PursuitEnv` (or a wrapper of it) the traces come from.
      width, height: frame size in pixels (even, for H.264).
      overlays: what to draw on top of the scene.
      shadows: MuJoCo's shadows and reflections (4x slower with software GL; off by default).
      antialias: 4x multisampling (about 2.5x slower with software GL; off by default).
      chase_agent: the pursuer the chase camera follows.
      chase_distance, chase_elevation: chase camera distance (m) and elevation (degrees, < 0
        looks down).
    """

    def __init__(
        self,
        env: Any,
        width: int = 640,
        height: int = 480,
        overlays: Overlays = Overlays(),
        shadows: bool = False,
        antialias: bool = False,
        chase_agent: int = 0,
        chase_distance: float = 4.0,
        chase_elevation: float = -30.0,
    ):
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, (int, np.integer)) or not 16 <= value <= 4096 or value % 2:
                raise ValueError(f"{name} must be an even number of pixels in [16, 4096], got {value!r}")
        self.env = base_env(env)
        n = self.env.n_pursuers
        if not 0 <= chase_agent < n:
            raise ValueError(f"chase_agent must be a pursuer index in [0, {n - 1}], got {chase_agent}")
        mujoco = _mujoco()
        from pgf_mjx.sim import arena

        self._mj = mujoco
        self._sensor_height = arena.SENSOR_HEIGHT
        self.width, self.height = int(width), int(height)
        self.overlays = overlays
        self.chase_agent = chase_agent
        self.model = self.env.host_model(0)
        self._layout = 0
        self._layout_fields: dict[int, tuple[np.ndarray, ...]] = {}
        m = self.model
        m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), self.width)
        m.vis.global_.offheight = max(int(m.vis.global_.offheight), self.height)
        m.vis.quality.offsamples = 4 if antialias else 0
        # the arena's directional light plus the default headlight saturate a top-down view;
        # a softer headlight and no specular highlights keep the materials' colours in the image
        m.vis.headlight.ambient[:] = 0.35
        m.vis.headlight.diffuse[:] = 0.15
        m.vis.headlight.specular[:] = 0.0
        m.light_specular[:] = 0.0
        self.data = mujoco.MjData(m)
        self._qpos = np.concatenate([self.env.ids.pursuer_qpos, self.env.ids.evader_qpos[None]])
        try:
            self._renderer = mujoco.Renderer(m, self.height, self.width, max_geom=20000)
        except Exception as err:  # GL failures surface with assorted exception types
            raise RuntimeError(
                f"mujoco.Renderer failed with the {select_backend(verbose=False)} backend "
                f"({type(err).__name__}: {err})"
            ) from err
        scene = self._renderer.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(shadows)
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(shadows)
        self._option = mujoco.MjvOption()
        self._option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0
        self._top = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "top")
        if self._top < 0:
            raise ValueError("the arena model has no camera named 'top'")
        self._chase = mujoco.MjvCamera()
        self._chase.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._chase.distance = chase_distance
        self._chase.elevation = chase_elevation
        self._line_px = max(1.0, round(2.0 * self.height / 480.0))
        self._chase_cache: tuple[int, np.ndarray] | None = None
        self._zero3 = np.zeros(3)
        self._eye9 = np.eye(3).reshape(9)

    # -- lifetime ------------------------------------------------------------------------------
    def close(self) -> None:
        """Frees the GL context (do this explicitly: MuJoCo's `__del__` can fail at exit)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> "EpisodeRenderer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- model and data ------------------------------------------------------------------------
    def set_layout(self, index: int) -> None:
        """Places layout `index`'s obstacles in the model (copied from `env.host_model`). For drawing
        only: the copied geom fields do not include MuJoCo C's bounding-volume hierarchy, so simulate
        in C on `env.host_model(index)` itself, not on this model."""
        index = int(index)
        if not 0 <= index < self.env.n_layouts:
            raise ValueError(f"layout index must be in [0, {self.env.n_layouts - 1}], got {index}")
        if index == self._layout:
            return
        if index not in self._layout_fields:
            other = self.env.host_model(index)
            self._layout_fields[index] = tuple(
                np.array(getattr(other, f)) for f in ("geom_pos", "geom_size", "geom_rbound", "geom_aabb")
            )
        if self._layout not in self._layout_fields:
            self._layout_fields[self._layout] = tuple(
                np.array(getattr(self.model, f)) for f in ("geom_pos", "geom_size", "geom_rbound", "geom_aabb")
            )
        for f, value in zip(("geom_pos", "geom_size", "geom_rbound", "geom_aabb"), self._layout_fields[index]):
            getattr(self.model, f)[:] = value
        self._layout = index

    def set_pose(self, pose: np.ndarray) -> None:
        """Writes robot poses (n + 1, 3) [x, y, theta] into the data and runs `mj_forward`."""
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != self._qpos.shape:
            raise ValueError(f"pose must have shape {self._qpos.shape}, got {pose.shape}")
        self.data.qpos[self._qpos.reshape(-1)] = pose.reshape(-1)
        self.data.qvel[:] = 0.0
        self._mj.mj_forward(self.model, self.data)

    # -- projection (tests and annotations) ----------------------------------------------------
    def project(self, xyz: np.ndarray) -> np.ndarray:
        """Pixel (column, row) of world points (k, 3) in the top camera's image (pinhole model of
        the camera's pose and fovy; row 0 at the top)."""
        xyz = np.atleast_2d(np.asarray(xyz, dtype=np.float64))
        self._mj.mj_forward(self.model, self.data)
        pos = self.data.cam_xpos[self._top]
        rot = self.data.cam_xmat[self._top].reshape(3, 3)  # columns: camera x, y, z in world
        local = (xyz - pos) @ rot
        fovy = math.radians(float(self.model.cam_fovy[self._top]))
        f = 0.5 * self.height / math.tan(0.5 * fovy)
        depth = -local[:, 2]  # the camera looks along its -z
        col = 0.5 * self.width + f * local[:, 0] / depth
        row = 0.5 * self.height - f * local[:, 1] / depth
        return np.stack([col, row], axis=-1)

    # -- scene geoms ---------------------------------------------------------------------------
    def _geom(self, kind: int, size: Sequence[float], pos: Sequence[float], mat: np.ndarray, rgba: Sequence[float]) -> Any:
        scene = self._renderer.scene
        if scene.ngeom >= scene.maxgeom:
            raise RuntimeError(f"scene is full ({scene.maxgeom} geoms); draw fewer overlays (e.g. trail_steps)")
        g = scene.geoms[scene.ngeom]
        self._mj.mjv_initGeom(
            g, kind, np.asarray(size, np.float64), np.asarray(pos, np.float64),
            np.asarray(mat, np.float64).reshape(9), np.asarray(rgba, np.float32),
        )
        g.category = self._mj.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1
        return g

    def _segments(self, a: np.ndarray, b: np.ndarray, rgba: Sequence[float], width: float | None = None) -> None:
        """Line segments a[j] -> b[j] (k, 3); the per-segment loop stays in MuJoCo's C calls (a
        512-step trail is ~2000 segments a frame)."""
        scene = self._renderer.scene
        start, k = scene.ngeom, len(a)
        if start + k > scene.maxgeom:
            raise RuntimeError(f"scene is full ({scene.maxgeom} geoms); draw fewer overlays (e.g. trail_steps)")
        mj = self._mj
        init, connect, line = mj.mjv_initGeom, mj.mjv_connector, int(mj.mjtGeom.mjGEOM_LINE)
        decor = int(mj.mjtCatBit.mjCAT_DECOR)
        rgba = np.asarray(rgba, np.float32)
        width = float(self._line_px if width is None else width)
        a = np.ascontiguousarray(a, np.float64)
        b = np.ascontiguousarray(b, np.float64)
        geoms = scene.geoms
        for j in range(k):
            g = geoms[start + j]
            init(g, line, self._zero3, self._zero3, self._eye9, rgba)
            connect(g, line, width, a[j], b[j])
            g.category = decor
        scene.ngeom = start + k

    def _polyline(self, xy: np.ndarray, z: float, rgba: Sequence[float], width: float | None = None) -> None:
        xy = np.asarray(xy, np.float64)
        xy = xy[np.all(np.isfinite(xy), axis=-1)]
        if len(xy) < 2:
            return
        moved = np.any(xy[1:] != xy[:-1], axis=-1)
        pts = np.concatenate([xy, np.full((len(xy), 1), z)], axis=-1)
        self._segments(pts[:-1][moved], pts[1:][moved], rgba, width)

    def _disc(self, xy: np.ndarray, radius: float, z: float, rgba: Sequence[float]) -> None:
        self._geom(self._mj.mjtGeom.mjGEOM_CYLINDER, (radius, 0.002, 0), (xy[0], xy[1], z), np.eye(3), rgba)

    def _sector(self, xy: np.ndarray, heading: float, half_angle: float, radius: float, z: float, rgba: Sequence[float]) -> None:
        # mjGEOM_TRIANGLE spans (0, 0, 0), (1, 0, 0), (0, 1, 0) of its frame: a frame whose columns
        # are the two rim vectors makes it one slice of the fan
        n_slices = max(2, int(math.ceil(half_angle / (math.pi / 24))))
        angles = heading + np.linspace(-half_angle, half_angle, n_slices + 1)
        rim = radius * np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=-1)
        for u, v in zip(rim[:-1], rim[1:]):
            mat = np.column_stack([u, v, (0.0, 0.0, 1.0)])
            self._geom(self._mj.mjtGeom.mjGEOM_TRIANGLE, (1, 1, 1), (xy[0], xy[1], z), mat, rgba)

    def _ring(self, xy: np.ndarray, radius: float, z: float, rgba: Sequence[float], segments: int = 32) -> None:
        a = np.linspace(0.0, 2 * math.pi, segments + 1)
        pts = np.stack([xy[0] + radius * np.cos(a), xy[1] + radius * np.sin(a)], axis=-1)
        self._polyline(pts, z, rgba, 1.5 * self._line_px)

    def _sphere(self, xyz: Sequence[float], radius: float, rgba: Sequence[float]) -> None:
        self._geom(self._mj.mjtGeom.mjGEOM_SPHERE, (radius, 0, 0), xyz, np.eye(3), rgba)

    def _draw_overlays(self, trace: Trace, t: int) -> None:
        ov = self.overlays
        cfg = self.env.cfg
        n = trace.n_pursuers
        pose = np.asarray(trace.pose[t])
        if ov.trails:
            start = 0 if ov.trail_steps is None else max(0, t - ov.trail_steps)
            for r in range(n + 1):
                colour = EVADER_COLOUR if r == n else pursuer_colour(r)
                self._polyline(np.asarray(trace.pose[start : t + 1, r, :2]), OVERLAY_Z, (*colour, 1.0))
        if ov.fov:
            r_fov = float(trace.r_fov)
            for i in range(n):
                seen = bool(trace.target_visible[t, i])
                rgba = (*pursuer_colour(i), 0.40 if seen else 0.16)
                if cfg.fov_half_angle >= math.pi - 1e-6:
                    self._disc(pose[i, :2], r_fov, 0.5 * OVERLAY_Z, rgba)
                else:
                    self._sector(pose[i, :2], pose[i, 2], cfg.fov_half_angle, r_fov, 0.5 * OVERLAY_Z, rgba)
        if ov.lidar:
            ranges = np.asarray(trace.wall_lidar[t])
            k = ranges.shape[-1]
            angles = pose[:n, 2:3] + 2 * math.pi * np.arange(k)[None] / k
            origin = np.concatenate([pose[:n, :2], np.full((n, 1), self._sensor_height)], axis=-1)
            direction = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=-1)
            ends = origin[:, None] + ranges[..., None] * direction
            starts = np.broadcast_to(origin[:, None], ends.shape)
            self._segments(starts.reshape(-1, 3), ends.reshape(-1, 3), (*LIDAR_COLOUR, 0.6), 0.5 * self._line_px)
        if ov.guidance:
            self._draw_guidance(trace, t, n)
        capture = trace.capture_step()
        if ov.capture and capture is not None and t >= capture:
            evader_xy = pose[n, :2]
            self._disc(evader_xy, cfg.capture_radius, 1.5 * OVERLAY_Z, (*CAPTURE_COLOUR, 0.35))
            self._ring(evader_xy, cfg.capture_radius, 2.0 * OVERLAY_Z, (*CAPTURE_COLOUR, 1.0))
            self._sphere((evader_xy[0], evader_xy[1], 0.9), 0.12, (*CAPTURE_COLOUR, 1.0))

    def _draw_guidance(self, trace: Trace, t: int, n: int) -> None:
        if trace.path is not None:
            for i in range(n):
                self._polyline(np.asarray(trace.path[t, i]), 2.5 * OVERLAY_Z, (*pursuer_colour(i), 1.0))
        if trace.waypoint is not None:
            for i in range(n):
                w = np.asarray(trace.waypoint[t, i])
                if np.all(np.isfinite(w)):
                    self._sphere((w[0], w[1], 0.08), 0.07, (*pursuer_colour(i), 1.0))
        if trace.subgoal is not None:
            for i in range(n):
                g = np.asarray(trace.subgoal[t, i])
                if not np.all(np.isfinite(g)):
                    continue
                pursuing = trace.mode is not None and int(trace.mode[t, i]) == 0
                edge = EVADER_COLOUR if pursuing else pursuer_colour(i)
                self._geom(
                    self._mj.mjtGeom.mjGEOM_BOX, (0.12, 0.12, 0.04), (g[0], g[1], 0.05),
                    np.eye(3), (*edge, 0.9),
                )

    # -- frames --------------------------------------------------------------------------------
    def _chase_heading(self, trace: Trace, t: int) -> float:
        key = id(trace)
        if self._chase_cache is None or self._chase_cache[0] != key:
            self._chase_cache = (key, smoothed_heading(np.asarray(trace.pose[:, self.chase_agent, 2])))
        return float(self._chase_cache[1][t])

    def frame(self, trace: Trace, t: int, camera: str = "top") -> np.ndarray:
        """The (height, width, 3) uint8 image of step `t` of an unbatched trace ("both": the top
        and chase views side by side, (height, 2 width, 3))."""
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {CAMERAS}, got {camera!r}")
        steps = np.shape(trace.pose)[0]
        if np.ndim(trace.pose) != 3:
            raise ValueError("frame() needs an unbatched trace: pick one with trace.episode(b)")
        if not -steps <= t < steps:
            raise ValueError(f"t must index the trace's {steps} states, got {t}")
        t = t % steps
        if camera == "both":
            return np.concatenate([self.frame(trace, t, "top"), self.frame(trace, t, "chase")], axis=1)
        self.set_layout(int(trace.layout))
        self.set_pose(np.asarray(trace.pose[t]))
        if camera == "top":
            cam: Any = self._top
        else:
            cam = self._chase
            xy = np.asarray(trace.pose[t, self.chase_agent, :2])
            cam.lookat[:] = (xy[0], xy[1], self._sensor_height)
            cam.azimuth = math.degrees(self._chase_heading(trace, t))
        self._renderer.update_scene(self.data, cam, self._option)
        self._draw_overlays(trace, t)
        return self._renderer.render()

    def frames(self, trace: Trace, camera: str = "top") -> Iterator[np.ndarray]:
        """Frames of steps 0..length of the episode (`trace.length() + 1` images)."""
        for t in range(trace.length() + 1):
            yield self.frame(trace, t, camera)


# -- video ---------------------------------------------------------------------------------------


def progress(items: Iterable[Any], total: int, desc: str = "") -> Iterator[Any]:
    """Iterates `items` with a progress bar on stderr: tqdm when installed, else a text bar."""
    try:
        from tqdm import tqdm
    except ImportError:
        tqdm = None
    if tqdm is not None:
        yield from tqdm(items, total=total, desc=desc, unit="frame")
        return
    start = time.perf_counter()
    shown = -1
    width = 30
    for k, item in enumerate(items, 1):
        yield item
        percent = int(100 * k / max(total, 1))
        if percent != shown or k == total:
            shown = percent
            filled = int(width * k / max(total, 1))
            elapsed = time.perf_counter() - start
            rate = k / elapsed if elapsed > 0 else 0.0
            sys.stderr.write(
                f"\r{desc} [{'#' * filled}{'.' * (width - filled)}] {k}/{total} "
                f"{elapsed:5.1f}s {rate:5.1f} frame/s"
            )
            sys.stderr.flush()
    sys.stderr.write("\n")


def write_video(path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float = 10.0) -> int:
    """Encodes frames as an H.264 mp4 (imageio-ffmpeg, yuv420p) and returns how many it wrote.

    Encoding runs in ffmpeg's own process while the next frames render.
    """
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"video path must end in .mp4, got {path}")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    count = 0
    writer = imageio.get_writer(
        str(path), fps=fps, codec="libx264", pixelformat="yuv420p", quality=7,
        macro_block_size=2, ffmpeg_log_level="error",
        # x264's default preset takes the CPU the software renderer needs; veryfast keeps up
        ffmpeg_params=["-preset", "veryfast"],
    )
    try:
        for image in frames:
            writer.append_data(image)
            count += 1
    finally:
        writer.close()
    return count


def write_gif(path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float = 10.0, width: int = 256,
              colours: int = 32, stride: int = 1) -> int:
    """Writes every `stride`-th frame (and the last) as a looping animated GIF, each scaled to `width`
    pixels and drawn from one palette of `colours` colours (a README-sized file), and returns how
    many it wrote."""
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"GIF path must end in .gif, got {path}")
    if not fps > 0 or width < 16 or not 2 <= colours <= 256 or stride < 1:
        raise ValueError(f"fps must be > 0, width >= 16, colours in [2, 256] and stride >= 1, got {fps}, {width}, "
                         f"{colours}, {stride}")
    from PIL import Image

    images, last = [], None
    for i, image in enumerate(frames):
        last = image
        if i % stride == 0:
            images.append(np.asarray(image))
            last = None
    if last is not None:  # the capture frame ends the clip whatever the stride
        images.append(np.asarray(last))
    if not images:
        raise ValueError("no frames to write")
    images = [Image.fromarray(a) for a in images]
    images = [im.resize((width, max(1, round(im.height * width / im.width))), Image.LANCZOS) for im in images]
    # one palette for the whole clip, from a strip of frames across it: no flicker between frames
    sample = Image.new("RGB", (width, images[0].height * min(8, len(images))))
    for i, im in enumerate(images[:: max(1, len(images) // 8)][:8]):
        sample.paste(im, (0, i * im.height))
    palette = sample.quantize(colours, method=Image.Quantize.MEDIANCUT)
    quantized = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    path.parent.mkdir(parents=True, exist_ok=True)
    quantized[0].save(path, save_all=True, append_images=quantized[1:], duration=round(1000 / fps), loop=0,
                      optimize=True)
    return len(quantized)


def export_episode(
    renderer: EpisodeRenderer,
    trace: Trace,
    path: str | os.PathLike,
    camera: str = "top",
    fps: float = 10.0,
    show_progress: bool = True,
    stride: int = 1,
) -> int:
    """Writes one episode (steps 0..length) as an mp4, or a .gif (`write_gif`, every `stride`-th step),
    and returns its frame count."""
    if camera not in CAMERAS:
        raise ValueError(f"camera must be one of {CAMERAS}, got {camera!r}")
    total = trace.length() + 1
    frames = renderer.frames(trace, camera)
    if show_progress:
        frames = progress(frames, total, desc=f"rendering {Path(path).name}")
    if Path(path).suffix.lower() == ".gif":
        return write_gif(path, frames, fps, stride=stride)
    return write_video(path, frames, fps)


def tile(images: Sequence[np.ndarray], cols: int, pad: int = 2) -> np.ndarray:
    """Tiles equally sized images row-major into a grid with `pad` black pixels between them
    (missing cells of the last row stay black)."""
    if not images:
        raise ValueError("tile needs at least one image")
    if cols < 1:
        raise ValueError(f"cols must be >= 1, got {cols}")
    h, w, c = images[0].shape
    rows = -(-len(images) // cols)
    grid_h, grid_w = rows * h + (rows - 1) * pad, cols * w + (cols - 1) * pad
    # H.264 needs even sizes
    out = np.zeros((grid_h + grid_h % 2, grid_w + grid_w % 2, c), dtype=images[0].dtype)
    for k, image in enumerate(images):
        if image.shape != (h, w, c):
            raise ValueError(f"image {k} has shape {image.shape}, expected {(h, w, c)}")
        r, q = divmod(k, cols)
        out[r * (h + pad) : r * (h + pad) + h, q * (w + pad) : q * (w + pad) + w] = image
    return out


def grid_frames(renderer: EpisodeRenderer, traces: Trace, cols: int | None = None) -> Iterator[np.ndarray]:
    """Frames of a batch of episodes tiled into a grid (top camera), until the longest episode
    ends; finished episodes hold their last frame."""
    batch = traces.batch_size
    if batch is None:
        raise ValueError("grid_frames needs a batched trace (from record_batch)")
    cols = int(math.ceil(math.sqrt(batch))) if cols is None else cols
    episodes = [traces.episode(b) for b in range(batch)]
    lengths = [e.length() for e in episodes]
    for t in range(max(lengths) + 1):
        yield tile([renderer.frame(e, min(t, n), "top") for e, n in zip(episodes, lengths)], cols)


def export_grid(
    renderer: EpisodeRenderer,
    traces: Trace,
    path: str | os.PathLike,
    cols: int | None = None,
    fps: float = 10.0,
    show_progress: bool = True,
) -> int:
    """Writes a batch of episodes as one grid mp4 (see `grid_frames`); returns the frame count."""
    batch = traces.batch_size
    if batch is None:
        raise ValueError("export_grid needs a batched trace (from record_batch)")
    total = max(traces.episode(b).length() for b in range(batch)) + 1
    frames = grid_frames(renderer, traces, cols)
    if show_progress:
        frames = progress(frames, total, desc=f"rendering {batch} episodes")
    return write_video(path, frames, fps)


# -- figures -------------------------------------------------------------------------------------


def _new_figure(width_in: float, height_in: float) -> "Figure":
    # the object-oriented API draws with Agg and never needs a display (no pyplot state)
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), dpi=150, layout="constrained")


def _draw_arena(ax: Any, env: "PursuitEnv", layout_index: int, filled: bool = True) -> None:
    from matplotlib.patches import Circle, Rectangle

    lay = env.bank.layout(int(layout_index))
    size = lay.arena_size
    ax.add_patch(Rectangle((0, 0), size, size, fill=False, lw=2.0, ec="0.25", zorder=1))
    for c, r in zip(lay.centers, lay.radii):
        ax.add_patch(Circle(tuple(c), r, fc="#8c6b4d" if filled else "none", ec="#5b4331", lw=0.8, zorder=2))
    ax.set_xlim(-0.3, size + 0.3)
    ax.set_ylim(-0.3, size + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def trajectory_figure(env: Any, trace: Trace, title: str | None = None) -> "Figure":
    """The paper's qualitative figure of one episode: obstacles, each pursuer's path with a start
    circle and an end triangle pointing along its final heading, the evader's path ending in a
    star, the capture radius when captured, and the A* paths of the last step when present."""
    env = base_env(env)
    if np.ndim(trace.pose) != 3:
        raise ValueError("trajectory_figure needs an unbatched trace: pick one with trace.episode(b)")
    end = trace.length()
    pose = np.asarray(trace.pose[: end + 1])
    n = trace.n_pursuers
    fig = _new_figure(6.0, 6.0)
    ax = fig.add_subplot()
    _draw_arena(ax, env, int(trace.layout))
    for i in range(n):
        c = pursuer_colour(i)
        ax.plot(pose[:, i, 0], pose[:, i, 1], "-", color=c, lw=1.6, zorder=3, label=f"pursuer {i}")
        ax.plot(*pose[0, i, :2], "o", ms=8, mfc="white", mec=c, mew=2, zorder=4)
        ax.plot(*pose[-1, i, :2], marker=(3, 0, math.degrees(pose[-1, i, 2]) - 90.0), ms=11,
                color=c, mec="black", mew=0.6, zorder=5, ls="none")
        if trace.path is not None:
            p = np.asarray(trace.path[end, i])
            p = p[np.all(np.isfinite(p), axis=-1)]
            ax.plot(p[:, 0], p[:, 1], ":", color=c, lw=1.2, zorder=3)
    ax.plot(pose[:, n, 0], pose[:, n, 1], "--", color=EVADER_COLOUR, lw=1.4, zorder=3, label="evader")
    ax.plot(*pose[0, n, :2], "*", ms=10, mfc="white", mec=EVADER_COLOUR, mew=1.5, zorder=4)
    ax.plot(*pose[-1, n, :2], "*", ms=16, color=EVADER_COLOUR, mec="black", mew=0.6, zorder=6)
    capture = trace.capture_step()
    if capture is not None:
        from matplotlib.patches import Circle

        ax.add_patch(Circle(tuple(pose[-1, n, :2]), env.cfg.capture_radius, fill=False,
                            ec=CAPTURE_COLOUR * 0.8, lw=1.5, ls="-", zorder=5))
    outcome = f"captured at step {capture}" if capture is not None else f"not captured in {end} steps"
    ax.set_title(title or f"layout {int(trace.layout)}: {outcome}", fontsize=10)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    return fig


def confidence_figure(env: Any, trace: Trace, title: str | None = None) -> "Figure":
    """Confidence maps at the last recorded state (the capture step when captured): the team's
    (max over pursuers), then each pursuer's, with obstacles outlined and robots marked.

    Raises:
      ValueError: the trace has no confidence map (rolled out without the guidance layer).
    """
    env = base_env(env)
    if trace.confidence is None:
        raise ValueError(
            "this trace has no confidence map: it was rolled out without the guidance layer; record "
            "it through pgf_mjx.guidance.pgf.PGFEnv (e.g. --controller pid) to get one"
        )
    conf = np.asarray(trace.confidence, dtype=np.float32)
    if conf.ndim != 3:
        raise ValueError(f"confidence must be (n, h, w) of one episode, got shape {conf.shape}")
    size = env.cfg.arena_size
    res = trace.belief_res if trace.belief_res is not None else size / conf.shape[-1]
    extent = (0.0, conf.shape[-1] * res, 0.0, conf.shape[-2] * res)
    end = trace.length()
    pose = np.asarray(trace.pose[end])
    n = conf.shape[0]
    panels = [("team", conf.max(axis=0))] + [(f"pursuer {i}", conf[i]) for i in range(n)]
    fig = _new_figure(3.2 * len(panels) + 0.8, 3.6)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    image = None
    for ax, (name, grid) in zip(axes, panels):
        image = ax.imshow(grid, origin="lower", extent=extent, vmin=0.0, vmax=1.0, cmap="viridis",
                          interpolation="nearest", zorder=0)
        _draw_arena(ax, env, int(trace.layout), filled=False)
        for i in range(n):
            ax.plot(*pose[i, :2], marker=(3, 0, math.degrees(pose[i, 2]) - 90.0), ms=8,
                    color=pursuer_colour(i), mec="white", mew=0.6, ls="none", zorder=5)
        ax.plot(*pose[n, :2], "*", ms=12, color=EVADER_COLOUR, mec="white", mew=0.6, zorder=6)
        ax.set_title(name, fontsize=9)
    fig.colorbar(image, ax=list(axes), shrink=0.8, label="confidence")
    capture = trace.capture_step()
    when = f"at capture (step {capture})" if capture is not None else f"at step {end} (no capture)"
    fig.suptitle(title or f"confidence {when}", fontsize=10)
    return fig


def save_figure(fig: "Figure", path: str | os.PathLike) -> Path:
    """Writes a figure as PNG (creating the folder) and returns the path."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"figure path must end in .png, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
