"""The one rollout of whole episodes, for every caller that runs them: the evaluator (policies and
PID), the PID evaluation, the renderer, the demo and the fidelity check. A controller is a pure
`act(carry, state) -> (carry, action)`: its carry is whatever it keeps between steps (a recurrent
policy's hidden state, a PRNG key, or None). The trainer's unroll (`learn.mappo.rollout`) is the
learner's own: it samples actions and collects the PPO batch over auto-resetting episodes."""

from __future__ import annotations

from typing import Any, Callable

import jax

from pgf_mjx.sim.wrappers import freeze_done

Controller = Callable[[Any, Any], tuple[Any, jax.Array]]


def rollout(step: Callable[[Any, jax.Array], Any], act: Controller, state: Any, steps: int, carry: Any = None,
            record: Callable[[Any, jax.Array, Any], Any] | None = None, freeze: bool = True) -> tuple[Any, Any, Any]:
    """`steps` control steps from `state` under `act`, in one `lax.scan` (jit it).

    Args:
      step: (state, action) -> next state: an env's `step` (vmapped for a batch of episodes).
      act: the controller, `(carry, state) -> (carry, action)`.
      state: the first state, of one episode or of a batch.
      steps: control steps to run.
      carry: the controller's first carry.
      record: (state, action, next state) -> what to keep of each step (stacked on a leading time axis).
      freeze: episodes that ended stay as they ended (no auto-reset); False leaves that to the env.

    Returns:
      (last state, last carry, the records, or None without `record`).
    """

    def body(c, _):
        s, h = c
        h, action = act(h, s)
        nxt = step(s, action)
        if freeze:
            nxt = freeze_done(s, nxt)
        return (nxt, h), None if record is None else record(s, action, nxt)

    (last, carry), trace = jax.lax.scan(body, (state, carry), None, steps)
    return last, carry, trace
