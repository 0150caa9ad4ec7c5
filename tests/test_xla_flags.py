"""The XLA flags the command lines set before JAX starts (pgf_mjx/xla_flags.py)."""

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
