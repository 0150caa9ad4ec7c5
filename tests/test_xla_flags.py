"""The XLA flags the command lines set before JAX starts (pgf_mjx/xla_flags.py)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pgf_mjx import xla_flags

SCHEDULER = "--xla_cpu_enable_concurrency_optimized_scheduler=false"


def test_defaults_are_added_to_an_empty_environment():
    env = {}
    got = xla_flags.set_defaults(env)
    assert env["XLA_FLAGS"] == got
    assert sorted(got.split()) == sorted([SCHEDULER, "--xla_gpu_autotune_level=0"])


def test_a_flag_the_caller_names_keeps_the_callers_value_and_other_flags_stay():
    env = {"XLA_FLAGS": "--xla_gpu_autotune_level=4 --xla_dump_to=/tmp/d"}
    flags = xla_flags.set_defaults(env).split()
    assert flags.count("--xla_gpu_autotune_level=4") == 1
    assert "--xla_gpu_autotune_level=0" not in flags
    assert "--xla_dump_to=/tmp/d" in flags and SCHEDULER in flags
    assert xla_flags.set_defaults(env).split() == flags  # a second call adds nothing


def test_the_trainers_call_leaves_the_autotune_level_to_xla():
    env = {"XLA_FLAGS": "--xla_dump_to=/tmp/d"}
    assert xla_flags.set_defaults(env, autotune=True).split() == ["--xla_dump_to=/tmp/d", SCHEDULER]
    env = {"XLA_FLAGS": "--xla_gpu_autotune_level=0"}  # a caller's level still wins
    assert xla_flags.set_defaults(env, autotune=True).split() == ["--xla_gpu_autotune_level=0", SCHEDULER]


# -- every command line sets its flags before JAX's backend starts ------------------------------------------------
# JAX reads XLA_FLAGS once, when its first backend starts; a flag set after that is silently ignored. Each command
# below runs in a fresh interpreter whose first backend start prints the XLA_FLAGS of that moment and exits, so
# nothing compiles. Each command's arguments reach past the checks that touch JAX (layer switches, policies).

ROOT = Path(__file__).resolve().parent.parent
# One interpreter imports JAX, MuJoCo and every module of the package once (importing starts no backend: the test
# below), then forks a child per command; each child drops XLA_FLAGS, runs its command as __main__ and reports the
# flags of its first backend start. (A fresh interpreter per command gave the same results, in 3-4 s each.)
_FORK_SERVER = """
import importlib, json, os, pkgutil, runpy, signal, sys
os.environ.pop("XLA_FLAGS", None)
import jax, mujoco, pgf_mjx
from mujoco import mjx
for m in pkgutil.walk_packages(pgf_mjx.__path__, "pgf_mjx."):
    importlib.import_module(m.name)
from jax._src import xla_bridge
assert not xla_bridge.backends_are_initialized()
def first_backend(*args, **kwargs):
    print("FLAGS " + json.dumps(os.environ.get("XLA_FLAGS", "")), flush=True)
    os._exit(0)
xla_bridge.backends = first_backend
for i, (target, argv, log) in enumerate(json.loads(sys.argv[1])):
    pid = os.fork()
    if pid == 0:
        signal.alarm(120)  # a command that neither starts JAX nor returns dies instead of hanging the test
        fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        try:
            sys.argv = [target] + argv
            if target.endswith(".py"):
                runpy.run_path(target, run_name="__main__")
            else:
                runpy.run_module(target, run_name="__main__", alter_sys=True)
            print("NO BACKEND", flush=True)
        except BaseException as e:
            print("RAISED " + repr(e), flush=True)
        os._exit(0)
    os.waitpid(pid, 0)
"""
COMMANDS = [  # (command, arguments, keeps XLA's GPU autotuning)
    ("pgf_mjx.evaluate", ["--methods", "pid", "pgf_mappo", "--layer", "current", "--sizes", "10", "--episodes", "1",
                          "--switch", "pid:allocator=greedy", "--out", "{tmp}/eval"], False),
    ("pgf_mjx.eval.rule_eval", ["--sizes", "10", "--episodes", "1", "--pgf", "allocator=greedy", "--out", "{tmp}"], False),
    ("research.anatomy", ["--method", "pgf_mappo", "--layer", "current", "--size", "10", "--episodes", "1", "--pgf", "allocator=greedy",
                         "--out", "{tmp}/a.json"], False),
    ("research.sensitivity", ["--method", "pgf_mappo", "--layer", "current", "--size", "10", "--episodes", "1", "--out", "{tmp}"], False),
    ("pgf_mjx.eval.fidelity", ["--size", "10", "--envs", "1", "--steps", "1", "--out", "{tmp}/f.json"], False),
    ("pgf_mjx.demo", ["--arena", "10", "--episodes", "1"], False),
    ("render/figures.py", ["--size", "10", "--steps", "1", "--out-dir", "{tmp}"], False),
    ("render/export_video.py", ["--size", "10", "--steps", "1", "--out", "{tmp}/v.mp4"], False),
    ("pgf_mjx.bench", ["--arenas", "10", "--batch", "2", "--steps", "1", "--pgf", "allocator=greedy"], True),
    ("research.breakdown", ["--arena", "10", "--batch", "2", "--pgf", "allocator=greedy"], True),
    ("research.compute_time", ["--methods", "pid", "pgf_mappo", "--layer", "current", "--sizes", "10", "--steps", "1", "--out", "{tmp}"], True),
    ("train/mjx_train.py", ["--preset", "default", "layer.allocator=greedy", "--run-dir", "{tmp}/run"], True),
]


@pytest.fixture(scope="module")
def first_backend_logs(tmp_path_factory) -> dict[str, str]:
    """Per command, what its child printed: the FLAGS line of its first backend start, or why there was none."""
    root = tmp_path_factory.mktemp("flags")
    jobs = []
    for i, (command, args, _) in enumerate(COMMANDS):
        (root / str(i)).mkdir()
        jobs.append((command, [a.format(tmp=root / str(i)) for a in args], str(root / f"{i}.log")))
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    run = subprocess.run([sys.executable, "-c", _FORK_SERVER, json.dumps(jobs)], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, f"{run.stdout[-500:]} {run.stderr[-1500:]}"
    return {job[0]: Path(job[2]).read_text() if Path(job[2]).exists() else "(no log)" for job in jobs}


@pytest.mark.parametrize("command,args,autotune", COMMANDS, ids=[c[0] for c in COMMANDS])
def test_every_command_line_sets_its_flags_before_jax_starts(command, args, autotune, first_backend_logs):
    log = first_backend_logs[command]
    lines = [ln for ln in log.splitlines() if ln.startswith("FLAGS ")]
    assert lines, f"{command} never started a JAX backend: {log[-1500:]}"
    flags = json.loads(lines[0].removeprefix("FLAGS ")).split()
    assert SCHEDULER in flags, f"{command} started JAX before setting its XLA flags (had {flags})"
    assert ("--xla_gpu_autotune_level=0" in flags) != autotune, flags


def test_importing_any_module_starts_no_jax_backend():
    """So a caller (or a command line) can still set XLA_FLAGS after its imports: no module creates an array when
    it is imported."""
    code = ("import importlib, pkgutil, pgf_mjx\n"
            "for m in pkgutil.walk_packages(pgf_mjx.__path__, 'pgf_mjx.'): importlib.import_module(m.name)\n"
            "from jax._src import xla_bridge\n"
            "print('STARTED', xla_bridge.backends_are_initialized())\n")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert "STARTED False" in run.stdout, f"{run.stdout[-300:]} {run.stderr[-1500:]}"


def test_a_flag_set_after_jax_started_is_a_warning_not_a_silent_no_op(monkeypatch):
    import jax.numpy as jp

    jp.zeros(1)  # this process's backend is running
    assert xla_flags.backend_started()
    monkeypatch.setenv("XLA_FLAGS", SCHEDULER)
    with pytest.warns(RuntimeWarning, match="--xla_gpu_autotune_level=0 will not take effect"):
        xla_flags.set_defaults()
    xla_flags.set_defaults()  # nothing left to add: no warning (pytest's default filters would show one)
    assert xla_flags.set_defaults({}) == xla_flags.set_defaults({})  # another mapping than os.environ: no warning
