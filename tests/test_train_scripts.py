"""train/ft20.sh and train/table1.sh hand the trainer the overrides they document (a stand-in python3 on
PATH records each command line instead of training)."""

import importlib.util
import os
import shlex
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _calls(tmp_path: Path, script: str, *args: str, **env: str) -> list[list[str]]:
    log = tmp_path / "calls.txt"
    fake = tmp_path / "bin" / "python3"
    fake.parent.mkdir()
    fake.write_text(f'#!/bin/sh\nprintf "%s\\n" "$*" >> {shlex.quote(str(log))}\n')
    fake.chmod(0o755)
    run_env = {**os.environ, "PATH": f"{fake.parent}{os.pathsep}{os.environ['PATH']}", **env}
    subprocess.run(["bash", str(ROOT / "train" / script), *args], check=True, env=run_env, cwd=tmp_path)
    return [line.split() for line in log.read_text().splitlines()]


def test_ft20_runs_each_method_from_its_policy_with_the_documented_overrides(tmp_path):
    calls = _calls(tmp_path, "ft20.sh", "RUNS", "pgf_mappo", "euclidean")
    assert len(calls) == 2
    for call, m in zip(calls, ("pgf_mappo", "euclidean")):
        assert call[:4] == ["train/mjx_train.py", "--preset", "table1", "--method"] and call[4] == m
        assert f"init_policy=checkpoints/{m}" in call and "seed=0" in call and "env.arena_size=20" in call and "env.layout_seed=1000" in call
        assert "stage_steps=0,0,0,0,12e6" in call and call[-2:] == ["--run-dir", f"RUNS/{m}"]
        assert not any(a.startswith("layer.") for a in call)


def test_ft20_second_chunk_and_extra_overrides(tmp_path):
    (call,) = _calls(tmp_path, "ft20.sh", "RUNS", "pgf_mappo", FT_FROM="runs/ft20", FT_SEED="1",
                     FT_STEPS="4e6", FT_EXTRA="layer.line_of_sight=true layer.reward.potential_at=cell")
    assert "init_policy=runs/ft20/pgf_mappo" in call and "seed=1" in call
    assert "stage_steps=0,0,0,0,4e6" in call
    assert call.index("layer.line_of_sight=true") > call.index("stage_steps=0,0,0,0,4e6")  # after the recipe: it wins
    assert "layer.reward.potential_at=cell" in call


def test_table1_trains_the_four_methods_by_default(tmp_path):
    calls = _calls(tmp_path, "table1.sh", "RUNS")
    assert [c[4] for c in calls] == ["pgf_mappo", "euclidean", "vanilla_mappo", "mappo_rnd"]
    assert all(c[5:] == ["--run-dir", f"RUNS/{c[4]}"] for c in calls)


def test_deterministic_sets_the_evaluations_kernels_before_training(monkeypatch, capsys):
    spec = importlib.util.spec_from_file_location("mjx_train", ROOT / "train" / "mjx_train.py")
    trainer = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(trainer)
    for extra, level0 in (([], False), (["--deterministic"], True)):
        monkeypatch.setenv("XLA_FLAGS", "")
        # the flags are set, then the unknown preset stops it before training; this process's JAX has started, so
        # setting them warns (tests/test_xla_flags.py checks a fresh interpreter)
        with pytest.raises(SystemExit), pytest.warns(RuntimeWarning, match="will not take effect"):
            trainer.main([*extra, "--preset", "no_such_preset"])
        assert "unknown preset 'no_such_preset'" in capsys.readouterr().err
        flags = os.environ["XLA_FLAGS"].split()
        assert ("--xla_gpu_autotune_level=0" in flags) is level0
        assert "--xla_cpu_enable_concurrency_optimized_scheduler=false" in flags
