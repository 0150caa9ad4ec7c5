"""The observation table: 53 values for N = 3, named slots, shape checks."""

from __future__ import annotations

import jax.numpy as jp
import numpy as np
import pytest

from pgf_mjx.guidance import observation


def test_sizes():
    assert observation.size(3) == 53
    assert [observation.size(n) for n in (1, 2, 5)] == [51, 52, 55]  # 50 + N: the ID one-hot grows
    paper = sum(s.size for s in observation.table(3) if s.named_by_paper)
    assert paper == 38 and observation.size(3) - paper == 15
    assert len({s.name for s in observation.table(3)}) == len(observation.table(3))


def test_build_orders_slots_and_checks_shapes():
    n = 3
    parts = {s.name: jp.full((n, s.size), float(i)) for i, s in enumerate(observation.table(n))}
    obs = np.asarray(observation.build(parts, n))
    assert obs.shape == (n, 53)
    expected = np.concatenate([np.full(s.size, float(i)) for i, s in enumerate(observation.table(n))])
    np.testing.assert_array_equal(obs[0], expected)
    with pytest.raises(ValueError, match="missing \\['v_guide'\\]"):
        observation.build({k: v for k, v in parts.items() if k != "v_guide"}, n)
    with pytest.raises(ValueError, match="'patch' must have shape \\(3, 9\\)"):
        observation.build({**parts, "patch": jp.zeros((3, 8))}, n)
