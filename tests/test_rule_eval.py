"""Table I arithmetic of the rule-based evaluation on hand-made episode outcomes."""

import numpy as np
import pytest

from pgf_mjx.eval import rule_eval
from pgf_mjx.eval.rule_eval import summarise, wilson


@pytest.mark.parametrize("k, n, lo, hi", [(5, 10, 0.2366, 0.7634), (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (196, 200, 0.9496, 0.9922)])
def test_wilson_interval_matches_published_values(k, n, lo, hi):
    got = wilson(k, n)
    assert got == pytest.approx((lo, hi), abs=5e-4)


def test_summary_of_hand_made_episodes():
    captured = np.array([True, True, False, True, False])
    steps = np.array([10, 30, 512, 20, 512])
    collisions = np.array([0, 2, 0, 0, 5])
    s = summarise(captured, steps, collisions)
    assert s["episodes"] == 5
    assert s["sr"] == pytest.approx(0.6)
    assert s["mean_steps"] == pytest.approx(20.0)  # successes only
    assert s["median_steps"] == pytest.approx(20.0)
    assert s["collision_rate"] == pytest.approx(0.4)
    assert s["clean_capture_rate"] == pytest.approx(0.4)  # episodes 0 and 3
    assert s["sr_ci95"] == pytest.approx(list(wilson(3, 5)))


def test_summary_without_successes_has_no_steps():
    s = summarise(np.zeros(4, bool), np.full(4, 512), np.zeros(4, int))
    assert s["sr"] == 0.0 and s["mean_steps"] is None and s["median_steps"] is None


def test_bad_pgf_override_is_a_clear_cli_error(capsys):
    with pytest.raises(SystemExit):
        rule_eval.main(["--sizes", "--coverage-episodes", "0", "--pgf", "search_memry=60"])
    assert "search_memry" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        rule_eval.main(["--sizes", "--coverage-episodes", "0", "--pgf", "search_memory=-1"])
    assert "search_memory must be >= 0" in capsys.readouterr().err


def test_overrides_parse_as_literals_and_bench_checks_them_first(capsys, monkeypatch):
    from pgf_mjx.eval import bench
    from pgf_mjx.cli import parse_overrides

    got = parse_overrides(["a=3", "b=0.5", "c=True", "d=None", "e=(1, 2)", "f=astar", "hfsm.lkp_expiry=40"])
    assert got == {"a": 3, "b": 0.5, "c": True, "d": None, "e": (1, 2), "f": "astar", "hfsm.lkp_expiry": 40}
    # true/false in any case are bools (the trainer's KEY=VALUE spelling), never truthy strings
    assert parse_overrides(["a=true", "b=FALSE", "c=False"]) == {"a": True, "b": False, "c": False}
    with pytest.raises(SystemExit, match="KEY=VALUE"):
        parse_overrides(["tick_allocation"])

    def no_benchmark(*args, **kwargs):
        raise AssertionError("the benchmark ran before --pgf was checked")

    monkeypatch.setattr(bench, "bench_batched", no_benchmark)
    with pytest.raises(SystemExit):
        bench.main(["--pgf", "hfsm.lkp_expry=40"])
    assert "unknown HFSMConfig keys ['lkp_expry']" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # bench builds its env with auto_reset=True itself
        bench.main(["--pgf", "auto_reset=False"])
    assert "auto_reset" in capsys.readouterr().err


def test_device_meta_records_the_matmul_precision_and_xla_flags(monkeypatch):
    import jax

    before = jax.config.jax_default_matmul_precision
    monkeypatch.setenv("XLA_FLAGS", "--xla_gpu_autotune_level=0")
    try:
        jax.config.update("jax_default_matmul_precision", None)
        assert rule_eval.device_meta() == {"device": "cpu:cpu", "matmul_precision": "default", "jax": jax.__version__,
                                           "xla_flags": "--xla_gpu_autotune_level=0"}
        jax.config.update("jax_default_matmul_precision", "highest")
        assert rule_eval.device_meta()["matmul_precision"] == "highest"
        monkeypatch.delenv("XLA_FLAGS")
        assert rule_eval.device_meta()["xla_flags"] == ""
    finally:
        jax.config.update("jax_default_matmul_precision", before)
