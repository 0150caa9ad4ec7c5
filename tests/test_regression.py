"""One CPU row pinned: a change of the simulator, the layer or the evaluator that moves any episode
shows here. (The GPU rows of Table I are checked against results/eval/table1.json on the GPU
machine, docs/results.md, "Regression checks".)"""

import jax
import pytest

from pgf_mjx.eval import evaluate


def test_pid_episodes_on_cpu_are_pinned():
    """PID (Rule) on the 10x10 map, 8 episodes of evaluation seed 0, T_max 128. The values are the
    suite's, under its XLA flags (tests/conftest.py: LLVM optimisation level 0, which rounds otherwise
    than the command lines' default); the same starts and steps came from the code before the
    package moved into its layers."""
    if jax.default_backend() != "cpu":
        pytest.skip("the pinned digests are the CPU's; a GPU plays other episodes")
    rows, records = evaluate.evaluate(["pid"], sizes=[10], episodes=8, steps=128, seed=0)
    assert rows[0]["starts"] == "26f7771c1573260c"
    assert [r["steps"] for r in records] == [39, 30, 128, 47, 39, 57, 128, 34]
    assert rows[0]["episodes_digest"] == "f943c301a5444838"
