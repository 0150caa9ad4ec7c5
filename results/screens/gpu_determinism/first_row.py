"""The first row of an evaluation, with the other methods of its command set up but not run: which of them change
the episodes the first one plays (`gpu_composition.sh`).

    python results/screens/gpu_determinism/first_row.py NAME --policy NAME=DIR ... [--switch NAME:KEY=VALUE ...] \
        [--episodes N] METHOD...

on the 20x20 dev starts (1000 by default), and prints one JSON line: the variant's NAME, the first method's row (SR,
starts, episodes digest) and the device.
"""

from __future__ import annotations

import argparse
import json

from pgf_mjx import xla_flags

xla_flags.set_defaults()


class _Stop(Exception):
    pass


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("name")
    p.add_argument("--policy", action="append", default=[])
    p.add_argument("--switch", action="append", default=[])
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("methods", nargs="+")
    a = p.parse_args()
    import jax

    from pgf_mjx import evaluate

    first = {}

    def stop(row, recs):
        first.update(row)
        raise _Stop

    try:
        evaluate.evaluate(a.methods, [20], a.episodes, policies=evaluate.parse_policies(p, a.policy), layout_set="dev",
                          switches=evaluate.parse_switches(p, a.switch), on_row=stop)
    except _Stop:
        pass
    print(json.dumps({"variant": a.name, "methods": a.methods, "method": first["method"], "sr": first["sr"],
                      "starts": first["starts"], "episodes_digest": first["episodes_digest"],
                      "device": str(jax.devices()[0].device_kind)}))


if __name__ == "__main__":
    main()
