"""The installed package is self-contained: what it opens at run time lies inside it, and the wheel
carries the assets and none of research/ or tests/."""

from __future__ import annotations

import importlib.metadata
import os
import site
import sys
import tempfile
import warnings
import zipfile
from pathlib import Path

import jax
import mujoco
import pytest

import pgf_mjx

PACKAGE = Path(pgf_mjx.__file__).resolve().parent
REPO = PACKAGE.parent  # the checkout in development, site-packages when installed
PYPROJECT = REPO / "pyproject.toml"

# Python's audit hooks see every `open`/`io.open`/`os.open` from Python; hooks stay for the life of
# the process, so ours records only while `_RECORDING` holds a list.
_RECORDING: list[Path] | None = None


def _audit(event: str, args: tuple) -> None:
    if _RECORDING is not None and event == "open" and isinstance(args[0], (str, bytes, os.PathLike)):
        _RECORDING.append(Path(os.path.abspath(os.fsdecode(args[0]))))


sys.addaudithook(_audit)

# MuJoCo's C code opens the files it is given (and their <include>s, relative to them) out of the
# hooks' sight: record the paths handed to its Python loaders.
_LOADERS = [(mujoco.MjSpec, "from_file"), (mujoco.MjSpec, "from_zip"),
            (mujoco.MjModel, "from_xml_path"), (mujoco.MjModel, "from_binary_path")]


@pytest.fixture
def opened(monkeypatch):
    """The paths opened (by Python, or handed to MuJoCo's loaders) while the test runs, made absolute
    against the working directory of the moment."""
    global _RECORDING
    paths: list[Path] = []
    for cls, name in _LOADERS:
        original = getattr(cls, name)

        def loader(path, *args, _original=original, **kwargs):
            paths.append(Path(os.path.abspath(os.fsdecode(path))))
            return _original(path, *args, **kwargs)

        monkeypatch.setattr(cls, name, staticmethod(loader))
    _RECORDING = paths
    try:
        yield paths
    finally:
        _RECORDING = None


def _ignored_roots() -> list[Path]:
    roots = [Path(tempfile.gettempdir()), Path("/proc"), Path("/sys"), Path("/dev"),
             Path(sys.prefix), Path(sys.base_prefix), *map(Path, site.getsitepackages())]
    cache = jax.config.jax_compilation_cache_dir or os.environ.get("JAX_COMPILATION_CACHE_DIR")
    if cache:
        roots.append(Path(cache))
    # a root that holds the package (site-packages, a venv in /tmp) is left out: what lies beside
    # the package is checked
    return [r.resolve() for r in roots if not REPO.is_relative_to(r.resolve())]


def _outside_package(paths: list[Path]) -> list[Path]:
    """The project's paths among `paths` that are not inside the package.

    A path is the project's when it lies in the folder above the package (the checkout, or
    site-packages when installed) and, when installed, not in another distribution's files there
    (`jax/`, `mujoco.libs/`). Distribution metadata (`*.dist-info/`, `*.egg-info/`: importlib.metadata
    reads them all when JAX looks for its plugins), temporary files, /proc, /sys, /dev, the JAX
    compilation cache and the Python installation (a venv inside the checkout) are never the project's."""
    installed = not PYPROJECT.exists()
    others = {n for n in importlib.metadata.packages_distributions() if n != "pgf_mjx"} if installed else set()
    ignored = _ignored_roots()
    bad = []
    for p in {p.resolve() for p in paths}:
        if any(p.is_relative_to(r) for r in ignored) or not p.is_relative_to(REPO) or p.is_relative_to(PACKAGE):
            continue
        top = p.relative_to(REPO).parts[0] if p != REPO else ""
        if top.endswith((".dist-info", ".egg-info")) or installed and (top.split(".")[0] in others or top.endswith(".libs")):
            continue
        bad.append(p)
    return sorted(set(bad))


def test_run_time_files_are_inside_the_package(opened):
    from pgf_mjx.guidance.pgf import PGFEnv, make_pgf_config
    from pgf_mjx.sim import arena
    from pgf_mjx.sim.config import arena_config
    from pgf_mjx.sim.env import PursuitEnv

    env = PursuitEnv(arena_config(10))
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    state = jax.jit(env.step)(state, jax.numpy.zeros((env.cfg.n_pursuers, 2)))
    assert int(state.step) == 1
    PGFEnv(PursuitEnv(arena_config(15, n_layouts=2)), make_pgf_config())
    for name in ("materials", "pursuer", "evader"):
        mujoco.MjModel.from_xml_path(str(arena.ASSET_DIR / f"{name}.xml"))
    mujoco.MjModel.from_xml_string(arena.build_spec(10.0, 3, 4).to_xml())

    # the assets were read where they are installed, through MuJoCo's loaders
    assert {p.resolve() for p in opened} >= {arena.ASSET_DIR / f"{n}.xml" for n in ("materials", "pursuer", "evader")}
    assert arena.ASSET_DIR.is_relative_to(PACKAGE)
    assert _outside_package(opened) == []


def test_the_check_sees_a_file_outside_the_package(opened, tmp_path):
    # beside the package (the checkout's root, or site-packages/) and beside it through a relative path
    for p in (REPO / "x", PACKAGE / ".." / "assets" / "mjcf" / "materials.xml"):
        with pytest.raises(OSError):
            open(p)
    with pytest.raises(ValueError):
        mujoco.MjSpec.from_file(str(REPO / "assets" / "mjcf" / "materials.xml"))
    open(tmp_path / "scratch", "w").close()  # a temporary file is not the project's
    assert _outside_package(opened) == sorted({REPO / "x", REPO / "assets" / "mjcf" / "materials.xml"})


def test_assets_from_a_zipped_package_are_copied_to_disk(tmp_path, monkeypatch):
    from pgf_mjx.sim import arena

    archive = tmp_path / "pgf_mjx.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for f in sorted(arena.ASSET_DIR.iterdir()):
            z.write(f, f"pgf_mjx/assets/mjcf/{f.name}")
    monkeypatch.setattr(arena.importlib.resources, "files", lambda pkg: zipfile.Path(archive, f"{pkg}/"))
    copy = arena._asset_dir()
    assert sorted(p.name for p in copy.iterdir()) == sorted(p.name for p in arena.ASSET_DIR.iterdir())
    model = mujoco.MjModel.from_xml_path(str(copy / "pursuer.xml"))  # its <include> resolves beside it
    assert model.nsensor == arena.N_LIDAR


@pytest.mark.skipif(not PYPROJECT.exists(), reason="needs the source tree (pyproject.toml)")
def test_wheel_holds_the_package_data_and_nothing_else(tmp_path, monkeypatch):
    """The files a wheel of pyproject.toml holds, as setuptools' build_py computes them (no build)."""
    from setuptools.config.pyprojecttoml import apply_configuration
    from setuptools.dist import Distribution

    monkeypatch.chdir(REPO)
    dist = Distribution({"script_name": "setup.py"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # setuptools < 68: "[tool.setuptools] is still beta"
        apply_configuration(dist, str(PYPROJECT))
    build_py = dist.get_command_obj("build_py")
    build_py.build_lib = str(tmp_path)
    build_py.ensure_finalized()
    files = {Path(f).relative_to(tmp_path).as_posix() for f in build_py.get_outputs(include_bytecode=False)}

    assets = {f"pgf_mjx/{p.relative_to(PACKAGE).as_posix()}" for p in (PACKAGE / "assets").rglob("*") if p.is_file()}
    assert {f"pgf_mjx/assets/mjcf/{n}.xml" for n in ("materials", "pursuer", "evader")} <= assets <= files
    policies = {f"pgf_mjx/{p.relative_to(PACKAGE).as_posix()}" for p in (PACKAGE / "policies").rglob("*")
                if p.suffix in (".json", ".msgpack")}
    assert policies <= files
    sources = {f"pgf_mjx/{p.relative_to(PACKAGE).as_posix()}" for p in PACKAGE.rglob("*.py")}
    assert sources <= files
    assert all(f.startswith("pgf_mjx/") for f in files), sorted(f for f in files if not f.startswith("pgf_mjx/"))
    assert not any("__pycache__" in f or f.endswith(".pyc") for f in files)
    assert "orbax-checkpoint" not in " ".join(dist.install_requires)
