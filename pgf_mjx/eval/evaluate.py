"""Table I: every method on the same evaluation maps, spawns and keys.

    python -m pgf_mjx.evaluate --methods all --sizes 10 15 20 --episodes 200 --layer current --out results/eval
    python -m pgf_mjx.evaluate --methods pgf_mappo --policy pgf_mappo=runs/table1/pgf_mappo --out results/other   # another checkpoint
    python -m pgf_mjx.evaluate --methods all mine --policy mine=runs/mine   # an extra row
    python -m pgf_mjx.evaluate --methods pgf_mappo pid --sizes 20 --layout-set dev   # choose: results/eval_dev
    python -m pgf_mjx.evaluate --methods pid pgf_mappo --checkpoints checkpoints/chunk2/los --layer current --out DIR   # a 20x20 fine-tune
    python -m pgf_mjx.evaluate --methods pgf_mappo swapped --policy swapped=checkpoints/pgf_mappo \
        --switch swapped:guidance=euclidean --layout-set dev --out /tmp/swap   # a policy on another layer setting
    python -m pgf_mjx.evaluate --methods pgf_mappo euclidean --sizes 20 15 --family boulders   # results/eval_boulders

Frozen before any evaluation: the evader and the settings of curriculum stage 5 (R_fov 2.0 m,
evader 1.3 m/s), T_max 512; the starts of `rule_eval.starts` (10x10: the fixed training map with
spawn configuration i mod 64; 15x15 / 20x20: evaluation layout i mod L, L = --layouts, from seeds
`layout.EVAL_SEED_OFFSET + j`, disjoint from the training map) and the headings and evader keys of
--seed, the same for every method. `--layout-set dev` takes the 15x15 / 20x20 layouts from the
training (dev) seeds instead, for choosing between policies or settings; its tables (default
--out results/eval_dev, every row tagged `layout_set`) are not Table I and `--merge` refuses them. Learned policies act deterministically (tanh of the Gaussian
mean) on the PGF layer they were trained with (their policy.json), "w/o Angle Suppression" is the
PGF-MAPPO policy with the 45 deg sector suppression switched off at evaluation (not retrained);
`--switch NAME:KEY=VALUE` sets another `PGFConfig` switch for one method of the call the same way.
`--family boulders` evaluates on another 15/20 m layout family (`layout.FAMILIES`: fewer, larger
obstacles, same seeds), not Table I: its tables go to results/eval_boulders and `--merge` refuses them.

Policies are runtime data of one compiled rollout per (size, PGF switches): Vanilla MAPPO and
MAPPO + RND share one, PGF-MAPPO another. Writes under --out: episodes.csv (one row per episode),
table1.json, table1.md and timing.csv (compile and rollout seconds per method and size).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import time
from pathlib import Path

from pgf_mjx import xla_flags

from pgf_mjx.methods import METHODS, Method  # noqa: F401  (part of this module's API)


def paper_cell(method: str, size: int) -> tuple[float | None, int | None]:
    """The paper's (SR, mean capture steps) of a method and size, (None, None) where it has none."""
    m = METHODS.get(method)
    return m.paper.get(size, (None, None)) if m else (None, None)


def check_family(family: str, sizes: list[int], flag: str = "--sizes") -> None:
    """A ValueError when a layout family other than dense is asked for the fixed 10 m map; the
    message names the command's size option, `flag` ("--sizes" for a list, "--size" for one)."""
    if family != "dense" and 10 in sizes:
        fix = "drop 10 from --sizes" if flag == "--sizes" else f"use {flag} 15 or 20"
        raise ValueError(f"the {family} family has 15 and 20 m layouts only (10x10 is the one fixed training map): {fix}")


def resolve(names: list[str], extra=()) -> list[str]:
    """Method names ("all" expands to every method of `METHODS`; names in `extra` are extra policies
    given by --policy), checked."""
    out = []
    for name in names:
        if name == "all":
            out += [m for m in METHODS if m not in out]
        elif name not in METHODS and name not in extra:
            raise ValueError(f"unknown method {name!r}; methods: all, {', '.join(METHODS)}")
        elif name not in out:
            out.append(name)
    return out


# -- rollouts: one compiled rollout per (size, switches), policies as runtime data ------------------


def make_policy_rollout(pe, nets, n: int, steps: int, record=None):
    """jit(weights, layout, pose, keys) -> the last state of `n` episodes of a recurrent policy
    (`checkpoint.policy_controller`; finished episodes frozen, with their hidden state); with
    `record` (batched state after a step -> pytree), (last state, the records of every step stacked
    on a leading time axis)."""
    import jax

    from pgf_mjx.learn.checkpoint import policy_controller
    from pgf_mjx.sim.rollout import rollout

    def run(w, lay, pose, keys):
        s0 = jax.vmap(pe.reset_to)(lay, pose, keys)
        last, _, trace = rollout(jax.vmap(pe.step), policy_controller(nets, w, pe.n_pursuers), s0, steps,
                                 nets.initial_hidden(n * pe.n_pursuers), _keep(record))
        return last if record is None else (last, trace)

    return jax.jit(run)


def make_rule_rollout(pe, n: int, steps: int, record=None):
    """The PID (Rule) controller on the same starts (weights unused); `record` as in
    `make_policy_rollout`."""
    import jax

    from pgf_mjx.guidance import pid
    from pgf_mjx.sim.rollout import rollout

    def act(carry, s):
        return carry, jax.vmap(lambda x: pid.pid_action(pe, x))(s)

    def run(w, lay, pose, keys):
        last, _, trace = rollout(jax.vmap(pe.step), act, jax.vmap(pe.reset_to)(lay, pose, keys), steps,
                                 record=_keep(record))
        return last if record is None else (last, trace)

    return jax.jit(run)


def _keep(record):
    """A `record(state after a step)` as the rollout's `record(state, action, next state)`."""
    return None if record is None else (lambda s, a, nxt: record(nxt))


# -- the evaluation -----------------------------------------------------------------------------


def _digest(*arrays) -> str:
    """16 hex digits of the sha256 of the arrays' bytes, in order."""
    import numpy as np

    h = hashlib.sha256()
    for x in arrays:
        h.update(np.ascontiguousarray(np.asarray(x)).tobytes())
    return h.hexdigest()[:16]


def starts_digest(lay, pose, keys) -> str:
    """A short hash of the starts an episode batch ran from (layout indices, poses, evader keys)."""
    import jax

    return _digest(lay, pose, jax.random.key_data(keys) if jax.dtypes.issubdtype(keys.dtype, jax.dtypes.prng_key) else keys)


def episodes_digest(captured, steps) -> str:
    """A short hash of a row's outcomes: captured and steps of each episode, in episode order. Two
    rows with the same starts hash and the same digest ran the same episodes the same way."""
    import numpy as np

    captured, steps = np.asarray(captured), np.asarray(steps)
    if captured.shape != steps.shape or captured.ndim != 1:
        raise ValueError(f"captured and steps must be one value per episode, got shapes {captured.shape} and {steps.shape}")
    return _digest(captured.astype(np.uint8), steps.astype(np.int64))


_COMPILED: dict = {}  # (size, layouts, episodes, steps, switches, network) -> (env, jitted rollout, compiled)


class Evaluator:
    """Runs methods on one size's starts, compiling one rollout per PGF switch setting (kept for
    the process: evaluations of the same shapes reuse it)."""

    def __init__(self, size: int, episodes: int, layouts: int, steps: int, seed: int, layout_set: str = "eval",
                 family: str = "dense", env_overrides: dict | None = None):
        """`env_overrides`: `EnvConfig` fields changed for every run of this evaluator (diagnostics such as
        `anatomy --evader-range`; never Table I, whose env is frozen)."""
        import jax

        from pgf_mjx.eval import rule_eval

        self.size, self.episodes, self.layouts, self.steps, self.seed = size, episodes, layouts, steps, seed
        self.layout_set, self.family = layout_set, family
        self.env_overrides = dict(env_overrides or {})
        self._envs: dict = {}  # sorted switches -> PGFEnv (host-built: layout bank, spawn tables)
        self.lay, self.pose = rule_eval.starts(self._env({}), episodes, seed)
        self.keys = jax.random.split(jax.random.PRNGKey(seed + 1), episodes)

    @property
    def starts(self) -> str:
        """The hash of these starts (`starts_digest`)."""
        return starts_digest(self.lay, self.pose, self.keys)

    def _env(self, switches: dict):
        """The env of the layer's `switches`, built once per evaluator."""
        from pgf_mjx.eval import rule_eval

        key = tuple(sorted(switches.items()))
        if key not in self._envs:
            overrides = {**self.env_overrides, "layout_set": self.layout_set, "layout_family": self.family}
            self._envs[key] = rule_eval.make_envs(self.size, self.layouts, switches, overrides)
        return self._envs[key]

    def _rollout(self, pe, nets, record=None):
        """The jitted rollout of the PID controller (`nets` None) or of a policy of `nets` on `pe`."""
        if nets is None:
            return make_rule_rollout(pe, self.episodes, self.steps, record)
        return make_policy_rollout(pe, nets, self.episodes, self.steps, record)

    @staticmethod
    def _weights(pe, policy) -> dict:
        """The rollout's policy arguments (none for PID), once the policy fits `pe`."""
        if policy is None:
            return {}
        if pe.observation_size != policy.mean.shape[0]:
            raise ValueError(f"the policy takes {policy.mean.shape[0]} observations, the env gives {pe.observation_size}")
        return policy.weights()

    def _fn(self, switches: dict, nets):
        key = (self.size, self.layouts, self.layout_set, self.family, tuple(sorted(self.env_overrides.items())),
               self.episodes, self.steps, tuple(sorted(switches.items())),
               None if nets is None else (nets.obs_size, repr(nets.module)))
        if key not in _COMPILED:
            pe = self._env(switches)
            _COMPILED[key] = (pe, self._rollout(pe, nets), {})
        return _COMPILED[key]

    def trace(self, switches: dict, policy, record):
        """(last state, per-step records) of `policy` (None: PID) with the layer's `switches`:
        `record(env, batched state after a step)` stacked on a leading time axis (one rollout,
        compiled for this call only)."""
        import jax

        pe = self._env(switches)
        w = self._weights(pe, policy)
        fn = self._rollout(pe, None if policy is None else policy.nets, lambda s: record(pe, s))
        return jax.block_until_ready(fn(w, self.lay, self.pose, self.keys))

    def run(self, switches: dict, policy=None) -> dict:
        """Per-episode outcomes of `policy` (None: PID) with the PGF layer's `switches`."""
        import jax
        import numpy as np

        pe, fn, compiled = self._fn(switches, None if policy is None else policy.nets)
        w = self._weights(pe, policy)
        compile_s = 0.0
        if "fn" not in compiled:
            t0 = time.perf_counter()
            compiled["fn"] = fn.lower(w, self.lay, self.pose, self.keys).compile()
            compile_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        last = jax.block_until_ready(compiled["fn"](w, self.lay, self.pose, self.keys))
        run_s = time.perf_counter() - t0
        return {
            "captured": np.asarray(last.env.terminated), "steps": np.asarray(last.env.metrics.steps),
            "collisions": np.asarray(last.env.metrics.episode_collisions), "layout": np.asarray(self.lay),
            "starts": self.starts, "compile_s": compile_s, "run_s": run_s,
        }


def parse_switches(parser, items: list[str]) -> dict[str, dict]:
    """--switch NAME:KEY=VALUE items as {NAME: {KEY: value}}, each method's set checked by
    `PGFConfig` (`config.pgf_overrides`); a malformed item is `parser.error`."""
    from pgf_mjx import cli

    grouped: dict[str, list[str]] = {}
    for item in items:
        name, sep, kv = item.partition(":")
        if not sep or not name or "=" not in kv:
            parser.error(f"--switch takes NAME:KEY=VALUE (e.g. pgf_mappo:guidance=euclidean), got {item!r}")
        grouped.setdefault(name, []).append(kv)
    return {name: cli.pgf_overrides(parser, kvs, flag=f"--switch {name}") for name, kvs in grouped.items()}


def check_switches(switches: dict[str, dict], methods: list[str]) -> None:
    """A ValueError when `switches` name a method that is not among `methods`."""
    unused = sorted(set(switches) - set(methods))
    if unused:
        raise ValueError(f"--switch names {', '.join(unused)}, not among the methods {' '.join(methods)}")


def parse_policies(parser, items: list[str]) -> dict[str, str]:
    """--policy NAME=DIR pairs of a command line as {NAME: DIR}; a malformed pair is
    `parser.error`."""
    policies = {}
    for item in items:
        if "=" not in item:
            parser.error(f"--policy takes NAME=DIR, got {item!r}")
        name, path = item.split("=", 1)
        policies[name] = path
    return policies


def method_setup(name: str, checkpoints: str, policies: dict[str, str], layer: str | None = None):
    """(PGF switches, policy or None) of a method: a policy's switches rebuild the layer it was
    trained on (`Policy.layer_switches`), with the method's own evaluation switches over them.
    `layer="current"` lets a policy of an earlier layer run on today's (see `cli.add_layer_flag`)."""
    from pgf_mjx.learn import checkpoint

    m = METHODS.get(name) or Method(name, {}, name)  # an extra policy: its own switches
    if m.checkpoint is None:
        return {}, None
    path = policies.get(name) or policies.get(m.checkpoint) or os.path.join(checkpoints, m.checkpoint)
    policy = checkpoint.load_policy(path)
    return {**policy.layer_switches(layer == "current", name), **dict(m.switches)}, policy


def setup_methods(methods: list[str], checkpoints: str, policies: dict[str, str],
                  switches: dict[str, dict], layer: str | None = None) -> dict[str, tuple[dict, object]]:
    """{method: (PGF switches, policy or None)}: each method's own switches with `switches` set over them, the
    merge checked by `pgf.make_pgf_config` before anything compiles. A ValueError names the method and its merged
    switches (e.g. guidance="euclidean" over a policy trained with line_of_sight), or a policy of an earlier
    layer without `layer="current"`; a FileNotFoundError names a missing policy."""
    from pgf_mjx.guidance.pgf import make_pgf_config

    setups = {}
    for m in methods:
        own, policy = method_setup(m, checkpoints, policies, layer)
        merged = {**own, **switches.get(m, {})}
        try:
            make_pgf_config(**merged)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{m} runs the switches {merged} (its own, then the command's): {e}") from None
        setups[m] = (merged, policy)
    return setups


def evaluate(methods: list[str], sizes: list[int], episodes: int, layouts: int = 50, steps: int = 512,
             seed: int = 0, checkpoints: str = "checkpoints", policies: dict[str, str] | None = None,
             on_row=None, layout_set: str = "eval", switches: dict[str, dict] | None = None,
             family: str = "dense", layer: str | None = None, setups: dict | None = None) -> tuple[list[dict], list[dict]]:
    """(Table I rows, per-episode records) of `methods` x `sizes`; `on_row(row, records)` after each.
    `layout_set` "dev" draws the 15/20 m layouts from the training (dev) seeds: for choosing
    between policies without touching the evaluation layouts. `switches` {method: {key: value}}
    sets PGF switches of a method over its own (as "w/o Angle Suppression" does). `family` is the
    15/20 m layout family (`layout.FAMILIES`; Table I is "dense"). `layer` as in `method_setup`;
    `setups` (from `setup_methods`) skips loading the policies again."""
    from pgf_mjx.eval import rule_eval

    policies, switches = policies or {}, switches or {}
    methods = resolve(methods, policies)
    check_switches(switches, methods)
    check_family(family, sizes)
    setups = setups or setup_methods(methods, checkpoints, policies, switches, layer)
    rows, records = [], []
    for size in sizes:
        ev = Evaluator(size, episodes, layouts, steps, seed, layout_set, family)
        for m in methods:
            switches, policy = setups[m]
            res = ev.run(switches, policy)
            row = {"method": m, "label": METHODS[m].label if m in METHODS else m, "size": size, "layout_set": layout_set,
                   "layout_family": family,
                   **rule_eval.summarise(res["captured"], res["steps"], res["collisions"]),
                   # the paper's maps are dense; another family has no reference
                   **dict(zip(("paper_sr", "paper_steps"), paper_cell(m, size) if family == "dense" else (None, None))),
                   "switches": switches, "starts": res["starts"],
                   "episodes_digest": episodes_digest(res["captured"], res["steps"]),
                   "compile_s": res["compile_s"], "run_s": res["run_s"],
                   "env_steps_per_s": episodes * steps / res["run_s"]}
            recs = [{"method": m, "size": size, "episode": i, "layout": int(res["layout"][i]),
                     "captured": bool(res["captured"][i]), "steps": int(res["steps"][i]),
                     "collisions": int(res["collisions"][i])} for i in range(episodes)]
            rows.append(row)
            records += recs
            if on_row is not None:
                on_row(row, recs)
    return rows, records


def table_markdown(rows: list[dict], header: str) -> str:
    from pgf_mjx.eval import rule_eval

    lines = [header, "", "| method | size | SR (95% CI) | mean / median steps | collision rate | clean capture | paper SR / steps |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        paper = "-" if r["paper_sr"] is None else f"{100 * r['paper_sr']:.0f}% / {r['paper_steps']}"
        lines.append(f"| {r['label']} {rule_eval.table_cells(r)} {paper} |")
    return "\n".join(lines) + "\n"


def write_timing(path: Path, rows: list[dict]) -> None:
    """timing.csv: compile and rollout seconds of the rows that were timed (rule_eval's PID rows
    merged in carry no timing), each with its device."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "size", "episodes", "compile_s", "rollout_s", "env_steps_per_s", "device"])
        for r in rows:
            if r.get("env_steps_per_s"):
                w.writerow([r["method"], r["size"], r["episodes"], f"{r['compile_s']:.2f}", f"{r['run_s']:.3f}",
                            f"{r['env_steps_per_s']:.0f}", r["device"]])


_LAYOUT_WORDS = {"eval": "evaluation layouts", "dev": "DEV (training-seed) layouts, not Table I,"}


def layout_words(args: dict) -> str:
    """How a run's header names its layouts (set and family)."""
    family = args.get("family", "dense")
    words = _LAYOUT_WORDS[args.get("layout_set", "eval")]
    return words if family == "dense" else f"{family.upper()} ({family} family, not Table I) {words}"


def write(out: Path, meta: dict, rows: list[dict], records: list[dict]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, ["method", "size", "episode", "layout", "captured", "steps", "collisions"])
        w.writeheader()
        w.writerows(records)
    write_timing(out / "timing.csv", [{**r, "device": meta["device"]} for r in rows])
    (out / "table1.json").write_text(json.dumps({**meta, "rows": rows}, indent=1))
    header = (f"{meta['args']['episodes']} episodes per method and size, stage-5 settings (R_fov 2.0 m, evader 1.3 m/s), "
              f"T_max {meta['args']['steps']}, {meta['args']['layouts']} {layout_words(meta['args'])} "
              f"per 15/20 m size ({meta['device']}).")
    (out / "table1.md").write_text(table_markdown(rows, header))


def merge(sources: list[str], out: Path) -> list[dict]:
    """One Table I from several evaluation runs (folders written by `evaluate`, or rule_eval's
    pid_table.json for the PID rows), rows in `METHODS` order within each size; each row keeps
    the device and command it came from."""
    rows, records, devices = [], [], []
    for src in sources:
        path = Path(src)
        table = path / "table1.json" if path.is_dir() else path
        if not table.exists():
            raise FileNotFoundError(f"{table} not found: give evaluation folders (holding table1.json) or a pid_table.json")
        data = json.loads(table.read_text())
        if data.get("args", {}).get("layout_set", "eval") != "eval":
            raise ValueError(f"{table} was run on --layout-set {data['args']['layout_set']} layouts: only "
                             "evaluation-layout runs merge into Table I")
        if data.get("args", {}).get("family", "dense") != "dense":
            raise ValueError(f"{table} was run on the {data['args']['family']} layout family: only dense-family runs "
                             "merge into Table I")
        devices.append(data["device"])
        for r in data["rows"]:
            if r["method"] == "PID (Rule)":  # a rule_eval table: same starts (rule_eval.starts), PID only
                r = {**r, "method": "pid", "label": METHODS["pid"].label, "switches": {}, "starts": None,
                     "compile_s": None, "run_s": r["rollout_s"], "env_steps_per_s": None}
            rows.append({**r, "device": data["device"], "source": str(table)})
        if path.is_dir() and (path / "episodes.csv").exists():
            records += list(csv.DictReader(open(path / "episodes.csv")))
    order = {m: i for i, m in enumerate(METHODS)}
    rows.sort(key=lambda r: (r["size"], order.get(r["method"], len(order))))
    seen = set()
    for r in rows:
        if (r["method"], r["size"]) in seen:
            raise ValueError(f"{r['method']} on {r['size']}x{r['size']} appears in more than one source")
        seen.add((r["method"], r["size"]))
    out.mkdir(parents=True, exist_ok=True)
    if records:
        with open(out / "episodes.csv", "w", newline="") as f:
            w = csv.DictWriter(f, list(records[0]))
            w.writeheader()
            w.writerows(records)
    write_timing(out / "timing.csv", rows)
    (out / "table1.json").write_text(json.dumps({"device": sorted(set(devices)), "sources": sources, "rows": rows}, indent=1))
    (out / "table1.md").write_text(table_markdown(rows, f"Merged from {', '.join(sources)}."))
    return rows


def mcnemar_p(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value of paired binary outcomes: the binomial test of `only_a`
    against `only_b` (episodes captured by one method only) with p = 1/2; 1.0 when no pair differs."""
    n = only_a + only_b
    if only_a < 0 or only_b < 0:
        raise ValueError(f"discordant counts must be >= 0, got {only_a} and {only_b}")
    k = min(only_a, only_b)
    if 2 * k >= n - 1:  # a tie, or one apart: the smaller tail holds at least half the mass
        return 1.0
    term = total = 1  # C(n, 0); C(n, j + 1) = C(n, j) (n - j) / (j + 1), exact in integers
    for j in range(k):
        term = term * (n - j) // (j + 1)
        total += term
    return min(1.0, 2 * (total / 2**n))


def pair_counts(reference, method) -> dict:
    """Paired outcomes of two runs of the same episodes (equal-length bool sequences, episode i
    in both): the counts captured by both, by the reference only, by the method only and by
    neither, and the exact McNemar p-value."""
    a, b = [bool(x) for x in reference], [bool(x) for x in method]
    if len(a) != len(b):
        raise ValueError(f"paired runs need the same episodes, got {len(a)} and {len(b)} outcomes")
    both = sum(x and y for x, y in zip(a, b))
    only_ref = sum(x and not y for x, y in zip(a, b))
    only_other = sum(y and not x for x, y in zip(a, b))
    return {"episodes": len(a), "both": both, "only_reference": only_ref, "only_method": only_other,
            "neither": len(a) - both - only_ref - only_other, "mcnemar_p": mcnemar_p(only_ref, only_other)}


def paired(rows: list[dict], records: list[dict], reference: str) -> list[dict]:
    """Every method against `reference` on the same episodes, per size: the episodes captured by
    both, by the reference only and by the other only, and the exact McNemar p-value. Pairs need
    both methods' per-episode records and equal starts hashes: a row without a hash (PID rows
    merged from rule_eval), with other starts or without records is listed with the reason under
    "skipped"; a size where `reference` has no row is left out, one where it has no records is an
    error."""
    import numpy as np

    by = {}
    for r in records:
        c = r["captured"]
        if isinstance(c, (bool, np.bool_)):
            c = bool(c)
        elif c in ("True", "False"):  # episodes.csv
            c = c == "True"
        else:
            raise ValueError(f"captured must be a bool or 'True' / 'False', got {c!r} ({r['method']}, episode {r['episode']})")
        episodes = by.setdefault((r["method"], int(r["size"])), {})
        if int(r["episode"]) in episodes:
            raise ValueError(f"{r['method']} on {r['size']}x{r['size']}: episode {r['episode']} recorded twice")
        episodes[int(r["episode"])] = c
    starts = {(r["method"], int(r["size"])): r.get("starts") for r in rows}
    out = []
    for (method, size), st in starts.items():
        ref = (reference, size)
        if method == reference or ref not in starts:
            continue
        if ref not in by:
            raise ValueError(f"{reference} on {size}x{size} has no per-episode records: nothing to pair with")
        why = ("no starts hash" if st is None else "other starts" if st != starts[ref]
               else "no per-episode records" if (method, size) not in by else None)
        if why is not None:
            out.append({"size": size, "reference": reference, "method": method, "skipped": why})
            continue
        a, b = by[ref], by[(method, size)]
        if sorted(a) != sorted(b):
            raise ValueError(f"{method} and {reference} on {size}x{size}: different episode sets")
        out.append({"size": size, "reference": reference, "method": method,
                    **pair_counts([a[i] for i in sorted(a)], [b[i] for i in sorted(a)])})
    out.sort(key=lambda r: (r["size"], r["method"]))
    return out


def paired_markdown(pairs: list[dict]) -> str:
    lines = ["Paired on the same episodes (same starts hash): captured by both, by the reference only, by the "
             "method only, and the two-sided exact McNemar p-value.", "",
             "| size | reference | method | both | reference only | method only | neither | McNemar p |",
             "|---|---|---|---|---|---|---|---|"]
    skipped = [r for r in pairs if "skipped" in r]
    for r in pairs:
        if "skipped" in r:
            continue
        lines.append(f"| {r['size']}x{r['size']} | {r['reference']} | {r['method']} | {r['both']} | {r['only_reference']} "
                     f"| {r['only_method']} | {r['neither']} | {r['mcnemar_p']:.3g} |")
    if skipped:
        lines += ["", "Not paired: " + "; ".join(f"{r['method']} on {r['size']}x{r['size']} ({r['skipped']})" for r in skipped) + "."]
    lines += ["", "The p-values are per comparison, not corrected for the number of comparisons in the table."]
    return "\n".join(lines) + "\n"


def pair_text(p: dict) -> str:
    """A `pair_counts` result as screens print it: "both / reference only / method only, p = x"."""
    return f"{p['both']} / {p['only_reference']} / {p['only_method']}, p = {p['mcnemar_p']:.2g}"


def read_run(folder: Path, method: str) -> tuple[dict, list[bool]]:
    """One method's row of an evaluation folder (table1.json + episodes.csv, one size), with the card it ran on
    under "device" (the "gpu:" prefix dropped), and its captures in episode order: what screens pair across
    folders with `pair_counts`."""
    folder = Path(folder)
    data = json.loads((folder / "table1.json").read_text())
    rows = [r for r in data["rows"] if r["method"] == method]
    if len(rows) != 1:
        raise ValueError(f"{folder}: expected one row of {method!r} (one size), found {len(rows)}")
    with open(folder / "episodes.csv", newline="") as f:
        eps = sorted((int(r["episode"]), r["captured"] == "True") for r in csv.DictReader(f) if r["method"] == method)
    return {**rows[0], "device": data["device"].removeprefix("gpu:")}, [c for _, c in eps]


def pair_runs(reference: tuple[Path, str], other: tuple[Path, str]) -> tuple[dict, dict, dict]:
    """Two rows of evaluation folders, each (folder, method), paired episode for episode: (reference row, other
    row, `pair_counts`). Rows of other starts (starts hash) are an error, not a pairing."""
    ref, a = read_run(*reference)
    row, b = read_run(*other)
    if ref["starts"] != row["starts"]:
        raise ValueError(f"{other[0]}/{other[1]} ran other starts than {reference[0]}/{reference[1]}")
    return ref, row, pair_counts(a, b)


def write_paired(folder: Path, reference: str) -> list[dict]:
    """paired.{json,md} in an evaluation folder (table1.json + episodes.csv) against `reference`."""
    table, episodes = folder / "table1.json", folder / "episodes.csv"
    for f in (table, episodes):
        if not f.exists():
            raise FileNotFoundError(f"{f} not found: --paired takes a folder written by evaluate or --merge")
    try:
        rows = json.loads(table.read_text())["rows"]
        with open(episodes, newline="") as f:
            records = list(csv.DictReader(f))
        if reference not in {r["method"] for r in rows}:
            raise ValueError(f"{table} has no method {reference!r}; its methods: {', '.join(sorted({r['method'] for r in rows}))}")
        pairs = paired(rows, records, reference)
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(f"{folder} is not an evaluation folder written by evaluate or --merge ({type(e).__name__}: {e})") from e
    (folder / "paired.json").write_text(json.dumps(pairs, indent=1))
    (folder / "paired.md").write_text(paired_markdown(pairs))
    return pairs


def main(argv=None) -> None:
    xla_flags.set_defaults()  # first: JAX reads XLA_FLAGS once, when a check below may already start it
    from pgf_mjx import cli

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--methods", nargs="+", default=["all"], help=f"all or any of: {', '.join(METHODS)}")
    cli.add_episode_flags(p)
    cli.add_policy_flags(p, "use DIR as the policy of method (or checkpoint folder) NAME; another NAME adds a row "
                            "(list it in --methods) for the policy in DIR on the switches it was trained with")
    p.add_argument("--switch", action="append", default=[], metavar="NAME:KEY=VALUE",
                   help="set PGF switch KEY (a PGFConfig field) to VALUE for method NAME of this call, over the "
                        "switches it was trained with (give --out)")
    p.add_argument("--out", default=None, help="default results/eval (results/eval_dev with --layout-set dev, "
                   "results/eval[_dev]_FAMILY with another --family)")
    p.add_argument("--merge", nargs="+", default=None, metavar="SOURCE",
                   help="only merge earlier runs (folders, or rule_eval's pid_table.json) into one table under --out")
    p.add_argument("--paired", default=None, metavar="FOLDER",
                   help="only write FOLDER/paired.{md,json}: every method against --reference on the same episodes")
    p.add_argument("--reference", default="pgf_mappo", help="the reference method of --paired")
    args = p.parse_args(argv)
    if args.paired:
        try:
            write_paired(Path(args.paired), args.reference)
        except (FileNotFoundError, ValueError) as e:
            p.error(str(e))
        print((Path(args.paired) / "paired.md").read_text())
        return
    policies = parse_policies(p, args.policy)
    switches = parse_switches(p, args.switch)
    if args.merge and args.family != "dense":
        p.error(f"--merge builds Table I from dense-family runs: drop --family {args.family}")
    if args.out is None and args.layout_set == "eval" and not args.merge:
        replaced = sorted(k for k in policies if k in METHODS)
        if args.checkpoints != p.get_default("checkpoints") or replaced or switches:
            other = (f"--policy {', '.join(replaced)}" if replaced else "--switch" if switches
                     else f"--checkpoints {args.checkpoints}")
            table = "results/eval, is the committed Table I" if args.family == "dense" else \
                f"results/eval_{args.family}, holds Table I's policies on that family"
            p.error(f"{other} swaps Table I's policies: give --out (the default, {table})")
    if args.out is None:  # a dev run, or another family, never overwrites the committed Table I
        args.out = ("results/eval" + ("" if args.layout_set == "eval" else "_dev")
                    + ("" if args.family == "dense" else f"_{args.family}"))
    if args.merge:
        rows = merge(args.merge, Path(args.out))
        print((Path(args.out) / "table1.md").read_text())
        print(f"{len(rows)} rows")
        return
    try:
        methods = resolve(args.methods, policies)
        check_switches(switches, methods)
        check_family(args.family, args.sizes)
        setups = setup_methods(methods, args.checkpoints, policies, switches, args.layer)  # every policy there, every merge valid
    except (ValueError, FileNotFoundError) as e:
        p.error(str(e))
    from pgf_mjx.eval.rule_eval import device_meta

    meta = {**device_meta(), "args": vars(args)}
    device = meta["device"]
    out = Path(args.out)
    rows, records = [], []

    def on_row(row, recs):  # results are written as they come (a killed run keeps what it has)
        rows.append(row)
        records.extend(recs)
        write(out, meta, rows, records)
        print(json.dumps({k: row[k] for k in ("method", "size", "sr", "mean_steps", "collision_rate", "starts", "episodes_digest",
                                              "compile_s", "run_s")}),
              flush=True)

    t0 = time.perf_counter()
    evaluate(methods, args.sizes, args.episodes, args.layouts, args.steps, args.seed, args.checkpoints, policies, on_row,
             args.layout_set, switches, args.family, args.layer, setups)
    total = time.perf_counter() - t0
    print(table_markdown(rows, f"{args.episodes} episodes per cell ({device})"))
    print(f"total {total:.1f} s; compile {sum(r['compile_s'] for r in rows):.1f} s; "
          f"rollouts {sum(r['run_s'] for r in rows):.1f} s")


if __name__ == "__main__":
    main()
