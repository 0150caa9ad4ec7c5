"""Screen: what range noise and spurious returns on the pursuers' static rays (belief map rays,
wall lidar) do to PID's capture rate on dense 20x20, with sticky and with log-odds maps.

    PYTHONPATH=. python results/screens/ray_noise_pid_20_s1/ray_noise.py VARIANT [VARIANT ...]

VARIANT is `full`, `gauss_map:SIGMA` (add N(0, SIGMA m) to every belief-map ray distance, so
half the no-return rays at the lidar's range come back as hits just short of it),
`gausshit_map:SIGMA` (the same on the rays that hit something only; a no-return stays one),
`gauss_lidar:SIGMA` (the same on the wall lidar), or `gross_map:P` (each map ray, with
probability P, replaced by a uniform distance in [0, lidar range]: TF32's rare metre-size errors),
`short_map:P` / `long_map:P` (the same, uniform in [0, true distance] / [true distance, range]).
With `HIT_NUDGE=F` in the environment, `belief.HIT_NUDGE` (how far past a lidar hit, in cells,
the occupied mark goes; default 0.01) is F for the run, and the files are named `hitF_VARIANT`.
With `ODDS=K` (or `ODDS=K,CAP`), the maps use log-odds occupancy (`PGFConfig.map_odds_hit=K`,
`map_odds_cap=CAP`, default 8) instead of sticky occupancy, and the files are `oddsK_VARIANT`
(`oddsK-CAP_VARIANT` with a cap).
The noise is keyed by the bits of the poses the rays are cast from, so a run is reproducible.
Same starts as `sensitivity --method pid --size 20 --seed 1` (200 episodes); outcomes are paired
with the `full` run of this script.
"""
import json
import os
import sys
from pathlib import Path

import jax
import jax.numpy as jp

from pgf_mjx import belief, evaluate, rule_eval
from pgf_mjx.env import PursuitEnv

OUT = Path(__file__).parent
_static, _sense = PursuitEnv.static_rays, PursuitEnv.sense


def pose_key(pose):
    bits = jax.lax.bitcast_convert_type(pose, jp.uint32)
    return jax.random.fold_in(jax.random.PRNGKey(7), jp.sum(bits * jp.arange(1, bits.size + 1, dtype=jp.uint32).reshape(bits.shape)))


def patch(kind: str, value: float):
    PursuitEnv.static_rays, PursuitEnv.sense = _static, _sense
    if kind in ("gauss_map", "gausshit_map"):
        def static_rays(self, layout_index, pose, n_rays):
            d = _static(self, layout_index, pose, n_rays)
            top = self.cfg.lidar_range
            noisy = jp.clip(d + value * jax.random.normal(pose_key(pose), d.shape), 0.0, top)
            return noisy if kind == "gauss_map" else jp.where(d < top, noisy, d)  # gausshit: no-returns kept
        PursuitEnv.static_rays = static_rays
    elif kind in ("gross_map", "short_map", "long_map"):
        def static_rays(self, layout_index, pose, n_rays):
            d = _static(self, layout_index, pose, n_rays)
            k1, k2 = jax.random.split(pose_key(pose))
            bad = jax.random.uniform(k1, d.shape) < value
            u, top = jax.random.uniform(k2, d.shape), self.cfg.lidar_range
            wrong = {"gross_map": u * top, "short_map": u * d, "long_map": d + u * (top - d)}[kind]
            return jp.where(bad, wrong, d)
        PursuitEnv.static_rays = static_rays
    elif kind == "gauss_lidar":
        def sense(self, layout_index, pose, params):
            s = _sense(self, layout_index, pose, params)
            w = s.wall_lidar
            return s.replace(wall_lidar=jp.clip(w + value * jax.random.normal(pose_key(pose), w.shape), 0.0, self.cfg.lidar_range))
        PursuitEnv.sense = sense
    elif kind != "full":
        raise SystemExit(f"unknown variant {kind}")


def main():
    ev = evaluate.Evaluator(20, 200, 50, 512, 1, "eval", "dense")
    switches, policy = evaluate.method_setup("pid", "checkpoints", {})
    base_file = OUT / "full.json"
    hit = os.environ.get("HIT_NUDGE")
    if hit is not None:
        belief.HIT_NUDGE = float(hit)
    odds = os.environ.get("ODDS")
    if odds is not None:
        k, _, cap = odds.partition(",")
        switches = {**switches, "map_odds_hit": int(k), **({"map_odds_cap": int(cap)} if cap else {})}
    for variant in sys.argv[1:]:
        kind, _, value = variant.partition(":")
        patch(kind, float(value or 0))
        jax.clear_caches()
        evaluate._COMPILED.clear()
        res = ev.run(switches, policy)
        row = {"variant": variant, "hit_nudge": belief.HIT_NUDGE, "switches": switches, **rule_eval.summarise(res["captured"], res["steps"], res["collisions"]),
               "captured": [bool(c) for c in res["captured"]], "run_s": res["run_s"]}
        if base_file.exists() and variant != "full":
            base = json.loads(base_file.read_text())["captured"]
            row["paired_with_full"] = evaluate.pair_counts(jp.array(base), res["captured"])
        name = "full" if variant == "full" else variant.replace(":", "_")
        if hit is not None:
            name = f"hit{hit}_{name}"
        if odds is not None:
            name = f"odds{odds.replace(',', '-')}_{name}"
        (OUT / f"{name}.json").write_text(json.dumps({**rule_eval.device_meta(), **row}, indent=1))
        print(variant, {k: row[k] for k in row if k not in ("captured",)}, flush=True)


if __name__ == "__main__":
    main()
