"""Offscreen rendering: headless frames whose pixels agree with the arena, overlays, mp4 export.

Pixels are checked against the model itself: world points are projected through the top camera's
pose and field of view with a pinhole model (independent of MuJoCo's GL path), and the rendered
colour there is classified by chromaticity against the materials' rgba in the model.
"""

import dataclasses

import jax
import numpy as np
import pytest

from pgf_mjx.viz import render
from pgf_mjx.sim.config import make_config
from pgf_mjx.sim.env import PursuitEnv

W, H = 320, 240
STEPS = 8


@pytest.fixture(scope="module")
def backend() -> str:
    try:
        return render.select_backend()
    except RuntimeError as err:
        pytest.skip(f"no offscreen OpenGL backend on this machine: {err}")


@pytest.fixture(scope="module")
def plain(backend, train_env):
    """Renderer of the training map without overlays (colours of the scene alone)."""
    with render.EpisodeRenderer(train_env.env, W, H, render.Overlays.none()) as r:
        yield r


@pytest.fixture(scope="module")
def trace(train_env):
    env = train_env.env
    rollout_env, policy = render.make_policy(env, "search")
    return render.record(rollout_env, policy, jax.random.PRNGKey(7), STEPS)


def _palette(model) -> dict[str, np.ndarray]:
    import mujoco

    names = ("obstacle", "pursuer", "evader", "floor")
    out = {}
    for name in names:
        mid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, name)
        assert mid >= 0, name
        rgb = np.array(model.mat_rgba[mid, :3], dtype=np.float64)
        if name == "floor":  # textured checker: grey
            rgb = np.ones(3)
        out[name] = rgb
    return out


def _classify(pixel: np.ndarray, palette: dict[str, np.ndarray]) -> str:
    """Nearest material by chromaticity (lighting scales brightness, not hue)."""
    p = np.asarray(pixel, dtype=np.float64) + 1.0
    p = p / p.sum()
    return min(palette, key=lambda k: np.linalg.norm(p - palette[k] / palette[k].sum()))


def _at(image: np.ndarray, rc: np.ndarray) -> np.ndarray:
    col, row = np.round(rc).astype(int)
    assert 0 <= row < image.shape[0] and 0 <= col < image.shape[1], (row, col)
    return image[row, col]


def _obstacle_top(renderer) -> float:
    from pgf_mjx.sim import arena

    return 2 * arena.OBSTACLE_HALF_HEIGHT  # visual cylinders stand on the floor


def _check_obstacles(renderer, layout, image):
    palette = _palette(renderer.model)
    z = _obstacle_top(renderer)
    for c, r in zip(layout.centers, layout.radii):
        for dx, dy in [(0, 0), (0.6, 0), (-0.6, 0), (0, 0.6), (0, -0.6)]:
            p = renderer.project([c[0] + dx * r, c[1] + dy * r, z])[0]
            assert _classify(_at(image, p), palette) == "obstacle", (c, r, dx, dy)


def _far_floor_points(layout, pose, n=40, seed=0):
    """Floor points well away from obstacles (and their perspective sides) and robots."""
    rng = np.random.default_rng(seed)
    pts = []
    while len(pts) < n:
        q = rng.uniform(0.6, layout.arena_size - 0.6, size=2)
        clear_obst = np.all(np.linalg.norm(layout.centers - q, axis=-1) > layout.radii + 0.5)
        clear_robot = np.all(np.linalg.norm(pose[:, :2] - q, axis=-1) > 0.6)
        if clear_obst and clear_robot:
            pts.append(q)
    return np.array(pts)


def _still(pose: np.ndarray, layout: int) -> render.Trace:
    """A one-state trace of robots at `pose` in layout `layout`."""
    n = pose.shape[0] - 1
    return render.Trace(
        pose=pose[None], wall_lidar=np.full((1, n, 8), 1.0), target_visible=np.zeros((1, n), bool),
        terminated=np.zeros(1, bool), done=np.zeros(1, bool), layout=np.int32(layout),
        r_fov=np.float32(2.0),
    )


def test_top_frame_renders_headless(plain, trace):
    image = plain.frame(trace, 0, "top")
    assert image.shape == (H, W, 3) and image.dtype == np.uint8
    assert image.std() > 10  # not a blank buffer


def test_obstacle_pixels_where_the_arena_says(plain, trace, train_env):
    layout = train_env.env.bank.layout(0)
    image = plain.frame(trace, 0, "top")
    _check_obstacles(plain, layout, image)
    palette = _palette(plain.model)
    for q in _far_floor_points(layout, np.asarray(trace.pose[0])):
        p = plain.project([q[0], q[1], 0.0])[0]
        assert _classify(_at(image, p), palette) == "floor", q


def test_robot_colours_at_their_positions(plain, trace):
    palette = _palette(plain.model)
    n = trace.n_pursuers
    for t in (0, trace.length()):
        image = plain.frame(trace, t, "top")
        pose = np.asarray(trace.pose[t])
        for r in range(n + 1):
            p = plain.project([pose[r, 0], pose[r, 1], 0.22])[0]  # deck top
            expected = "evader" if r == n else "pursuer"
            assert _classify(_at(image, p), palette) == expected, (t, r, pose[r])


def test_layouts_switch_in_one_renderer(backend, dense_env):
    env = dense_env.env
    with render.EpisodeRenderer(env, W, H, render.Overlays.none()) as r:
        palette = _palette(r.model)
        for k in (1, 0, 2):
            pose = np.asarray(env.bank.spawns[k, 0])
            image = r.frame(_still(np.concatenate([pose, np.zeros((len(pose), 1))], axis=-1), k), 0)
            _check_obstacles(r, env.bank.layout(k), image)
            # the other layouts' obstacles are gone: their centres (away from this layout's) are floor
            other = env.bank.layout((k + 1) % 3)
            mine = env.bank.layout(k)
            for c in other.centers:
                if np.all(np.linalg.norm(mine.centers - c, axis=-1) > mine.radii + 0.9):
                    if np.all(np.linalg.norm(pose - c, axis=-1) > 0.6):
                        assert _classify(_at(image, r.project([c[0], c[1], 0.0])[0]), palette) == "floor"


def test_chase_camera_centres_its_pursuer(backend, train_env, trace):
    with render.EpisodeRenderer(train_env.env, W, H, render.Overlays.none(), chase_agent=1) as r:
        image = r.frame(trace, trace.length(), "chase")
        palette = _palette(r.model)
        assert _classify(image[H // 2, W // 2], palette) == "pursuer"
        both = r.frame(trace, 0, "both")
        assert both.shape == (H, 2 * W, 3)
        np.testing.assert_array_equal(both[:, :W], r.frame(trace, 0, "top"))


def test_fov_and_capture_overlays(backend, train_env, trace):
    env = train_env.env
    t = trace.length()
    pose = np.asarray(trace.pose[t])
    base = render.Overlays.none()
    with render.EpisodeRenderer(env, W, H, dataclasses.replace(base, fov=True)) as r:
        with_fov = r.frame(trace, t)
    with render.EpisodeRenderer(env, W, H, base) as r:
        without = r.frame(trace, t)
        inside, outside = [], []
        layout = env.bank.layout(0)
        for q in _far_floor_points(layout, pose, n=200, seed=1):
            d = np.linalg.norm(pose[: trace.n_pursuers, :2] - q, axis=-1)
            if d.min() < 0.8 * float(trace.r_fov):
                inside.append(q)
            elif d.min() > 1.2 * float(trace.r_fov):
                outside.append(q)
        assert inside and outside
        diff = lambda q: np.abs(  # noqa: E731
            _at(with_fov, r.project([q[0], q[1], 0.0])[0]).astype(int)
            - _at(without, r.project([q[0], q[1], 0.0])[0]).astype(int)
        ).sum()
        assert all(diff(q) > 15 for q in inside)
        assert all(diff(q) == 0 for q in outside)

        # capture marker: a beacon over the evader from the capture step on, not before
        captured = np.zeros_like(trace.terminated)
        captured[t:] = True
        fake = trace.replace(terminated=captured, done=captured | trace.done)
    with render.EpisodeRenderer(env, W, H, dataclasses.replace(base, capture=True)) as r:
        beacon = r.project([pose[-1, 0], pose[-1, 1], 0.9])[0]
        palette = dict(_palette(r.model), capture=render.CAPTURE_COLOUR)
        assert _classify(_at(r.frame(fake, t), beacon), palette) == "capture"
        if t > 0:
            before = np.asarray(fake.pose[t - 1])
            p = r.project([before[-1, 0], before[-1, 1], 0.9])[0]
            assert _classify(_at(r.frame(fake, t - 1), p), palette) != "capture"


def test_guidance_overlays_are_optional(backend, train_env, trace):
    """Sub-goals and A* paths appear when the trace has them (the guidance layer fills them)."""
    env = train_env.env
    n, steps = trace.n_pursuers, trace.pose.shape[0]
    goal = np.array([5.0, 5.0])  # the open centre of the training map
    subgoal = np.broadcast_to(goal, (steps, n, 2)).astype(np.float32)
    path = np.full((steps, n, 4, 2), np.nan, np.float32)
    path[:, :, 0] = [1.0, 5.0]
    path[:, :, 1] = [1.5, 5.0]  # two real points, the rest padding
    guided = trace.replace(subgoal=subgoal, mode=np.ones((steps, n), np.int32), path=path)
    ov = dataclasses.replace(render.Overlays.none(), guidance=True)
    with render.EpisodeRenderer(env, W, H, ov) as r:
        plain_img = r.frame(trace, 0)
        img = r.frame(guided, 0)
        pose = np.asarray(trace.pose[0])
        if np.all(np.linalg.norm(pose[:, :2] - goal, axis=-1) > 0.5):
            p = r.project([goal[0], goal[1], 0.09])[0]
            assert np.abs(_at(img, p).astype(int) - _at(plain_img, p).astype(int)).sum() > 30
        assert r._renderer.scene.ngeom > 0
    # a guidance-layer state: the simulator state as .env, HFSM and path beside it
    path0, goal0, mode0 = path[0], subgoal[0], np.zeros(n)
    hfsm = type("HFSM", (), {"subgoal": goal0, "mode": mode0})()
    state = type("PGFState", (), {"env": train_env.reset(jax.random.PRNGKey(0)), "path": path0, "hfsm": hfsm})()
    fields = render._step_fields(state)
    assert fields["path"] is path0 and fields["subgoal"] is goal0 and fields["mode"] is mode0
    assert fields["waypoint"] is None and fields["pose"] is state.env.pose


# imageio-ffmpeg starts ffmpeg with fork+exec; JAX warns about any fork, harmless when exec follows
@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")
def test_video_frame_count_read_back(backend, train_env, trace, tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "episode.mp4"
    with render.EpisodeRenderer(train_env.env, 160, 120) as r:
        n = render.export_episode(r, trace, out, "top", fps=10, show_progress=False)
        first = r.frame(trace, 0)
    expected = trace.length() + 1
    assert n == expected
    reader = imageio.get_reader(str(out))
    frames = [f for f in reader]
    reader.close()
    assert len(frames) == expected
    assert frames[0].shape == (120, 160, 3)
    assert np.abs(frames[0].astype(int) - first.astype(int)).mean() < 12  # lossy, but the same picture


def test_gif_is_small_one_palette_and_loops(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (120, 160, 3), dtype=np.uint8) for _ in range(5)]
    n = render.write_gif(tmp_path / "clip.gif", iter(frames), fps=10, width=64, colours=8)
    with Image.open(tmp_path / "clip.gif") as im:
        assert (n, im.n_frames, im.size, im.info["loop"], im.info["duration"]) == (5, 5, (64, 48), 0, 100)
        for i in range(im.n_frames):
            im.seek(i)
            assert len(im.convert("RGB").getcolors(1 << 16)) <= 8
    assert render.write_gif(tmp_path / "half.gif", iter(frames), stride=2) == 3  # frames 0, 2, 4
    assert render.write_gif(tmp_path / "end.gif", iter(frames[:4]), stride=2) == 3  # 0, 2 and the last, 3
    with pytest.raises(ValueError, match="must end in .gif"):
        render.write_gif(tmp_path / "clip.mp4", iter(frames))
    with pytest.raises(ValueError, match="no frames"):
        render.write_gif(tmp_path / "empty.gif", iter([]))


def test_grid_tiles_episodes(plain, trace):
    batched = jax.tree.map(lambda a: np.stack([a, a, a]), trace)
    assert batched.batch_size == 3
    frames = list(render.grid_frames(plain, batched, cols=2))
    assert len(frames) == trace.length() + 1
    single = plain.frame(trace, 0)
    grid = frames[0]
    assert grid.shape == (2 * H + 2, 2 * W + 2, 3)
    np.testing.assert_array_equal(grid[:H, :W], single)
    np.testing.assert_array_equal(grid[H + 2 :, W + 2 :], 0)  # the empty fourth cell


def test_episode_end_is_capture(trace):
    """length() stops at the first done step; later entries are frozen copies."""
    done = np.zeros_like(trace.done)
    done[3:] = True
    fake = trace.replace(done=done, terminated=done)
    assert fake.length() == 3 and fake.capture_step() == 3
    assert trace.length() == (STEPS if not trace.done.any() else int(np.flatnonzero(trace.done)[0]))


def test_trajectory_figure(train_env, trace, tmp_path):
    fig = render.trajectory_figure(train_env.env, trace)
    ax = fig.axes[0]
    layout = train_env.env.bank.layout(0)
    circles = [p for p in ax.patches if type(p).__name__ == "Circle"]
    assert len(circles) == layout.n_obstacles + (trace.capture_step() is not None)
    n = trace.n_pursuers
    paths = [line for line in ax.lines if line.get_linestyle() in ("-", "--") and len(line.get_xdata()) > 1]
    assert len(paths) == n + 1
    np.testing.assert_allclose(paths[0].get_xdata(), np.asarray(trace.pose[: trace.length() + 1, 0, 0]))
    path = render.save_figure(fig, tmp_path / "traj.png")
    assert path.stat().st_size > 10_000


def test_confidence_figure_needs_a_confidence_map(train_env, trace):
    with pytest.raises(ValueError, match="no confidence map"):
        render.confidence_figure(train_env.env, trace)
    n = trace.n_pursuers
    conf = np.random.default_rng(0).uniform(size=(n, 20, 20)).astype(np.float32)
    fig = render.confidence_figure(train_env.env, trace.replace(confidence=conf))
    images = [ax.images[0] for ax in fig.axes if ax.images]
    assert len(images) == n + 1
    np.testing.assert_allclose(images[0].get_array(), conf.max(0))
    np.testing.assert_allclose(images[0].get_extent(), [0, 10, 0, 10])


def test_bad_input_says_what_to_change(plain, train_env, trace, tmp_path):
    env = train_env.env
    with pytest.raises(ValueError, match="even"):
        render.EpisodeRenderer(env, 321, 240)
    with pytest.raises(ValueError, match="chase_agent"):
        render.EpisodeRenderer(env, 320, 240, chase_agent=env.n_pursuers)
    with pytest.raises(ValueError, match="steps"):
        render.make_rollout(env, lambda s: None, 0)
    with pytest.raises(ValueError, match="steps"):
        render.make_rollout(env, lambda s: None, env.cfg.max_steps + 1)
    with pytest.raises(ValueError, match="no policy in"):
        render.make_policy(env, "search", checkpoint=tmp_path / "missing.ckpt")
    with pytest.raises(ValueError, match="controller"):
        render.make_policy(env, "greedy")
    with pytest.raises(ValueError, match=".mp4"):
        render.write_video(tmp_path / "x.avi", [])
    with pytest.raises(ValueError, match="camera"):
        plain.frame(trace, 0, "side")
    with pytest.raises(ValueError, match="index"):
        plain.frame(trace, trace.pose.shape[0])
    try:
        import pgf_mjx.guidance.pgf  # noqa: F401
    except ImportError:
        with pytest.raises(RuntimeError, match="guidance layer"):
            render.make_policy(env, "pid")


def test_cli_frame_and_errors(backend, tmp_path):
    """The CLI's checks run before anything compiles."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "export_video", Path(__file__).resolve().parent.parent / "render" / "export_video.py"
    )
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    with pytest.raises(SystemExit, match="must end in"):
        cli.main(["--out", str(tmp_path / "x.avi")])
    with pytest.raises(SystemExit, match="layout must be 0"):
        cli.main(["--size", "10", "--layout", "2"])
    with pytest.raises(SystemExit, match="--family boulders needs --size 15 or 20"):
        cli.main(["--size", "10", "--family", "boulders"])
    with pytest.raises(SystemExit, match="grid video"):
        cli.main(["--episodes", "4", "--camera", "chase"])
    with pytest.raises(SystemExit, match="no policy in"):
        cli.main(["--size", "10", "--checkpoint", str(tmp_path / "nope"), "--out", str(tmp_path / "f.png")])
    committed = str(Path(__file__).resolve().parent.parent / "checkpoints" / "pgf_mappo")
    with pytest.raises(SystemExit, match="pass --layer current"):  # a policy of an earlier layer, not asked for
        cli.main(["--size", "10", "--checkpoint", committed, "--out", str(tmp_path / "f.png")])
