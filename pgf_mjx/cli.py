"""What the command lines share: the episode flags (`add_episode_flags`), the policy flags
(`add_policy_flags`) and KEY=VALUE overrides of the configs (`parse_overrides`, `pgf_overrides`)."""

from __future__ import annotations

import argparse
from typing import Any

SIZES = (10, 15, 20)  # arena sides (m): the fixed 10x10 training map, the 15 and 20 m layout banks


def add_episode_flags(p: argparse.ArgumentParser, *, sizes: tuple[int, ...] | None = SIZES, size: int | None = None,
                      episodes: int = 200, layouts: int = 50, steps: int = 512, layout_set: str = "eval",
                      family: bool = True, sizes_nargs: str = "+") -> None:
    """Which episodes a command runs: `--sizes` (several, default `sizes`) or `--size` (one, default
    `size`), `--episodes`, `--layouts`, `--steps` (T_max), `--seed`, `--layout-set` and `--family`."""
    from pgf_mjx.sim.layout import FAMILIES

    if size is not None:
        p.add_argument("--size", type=int, default=size, choices=SIZES, help="arena side, metres")
    else:
        p.add_argument("--sizes", type=int, nargs=sizes_nargs, default=list(sizes), choices=SIZES, help="arena sides, metres")
    p.add_argument("--episodes", type=int, default=episodes)
    p.add_argument("--layouts", type=int, default=layouts, help="layouts of the bank per 15/20 m size")
    p.add_argument("--steps", type=int, default=steps, help="T_max")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--layout-set", default=layout_set, choices=["eval", "dev"],
                   help="15/20 m layouts: the evaluation seeds (Table I), or dev (training) seeds for choosing between "
                        "policies and settings without touching the evaluation layouts")
    if family:
        p.add_argument("--family", default="dense", choices=list(FAMILIES),
                       help="15/20 m layout family (pgf_mjx.sim.layout.FAMILIES); Table I is dense")


def add_policy_flags(p: argparse.ArgumentParser, policy_help: str | None = None) -> None:
    """Where the learned methods' policies come from: `--checkpoints`, `--policy NAME=DIR`, and
    `--layer current`, which runs a policy trained on an earlier guidance layer on today's."""
    p.add_argument("--checkpoints", default="checkpoints", help="folder holding one policy folder per learned method")
    p.add_argument("--policy", action="append", default=[], metavar="NAME=DIR",
                   help=policy_help or "use DIR as the policy of method (or checkpoint folder) NAME")
    add_layer_flag(p)


def add_layer_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--layer", choices=["current"], default=None,
                   help="current: run policies trained on an earlier guidance layer (policy.json: layer earlier) on "
                        "today's layer, with one warning line each; without it they are refused")


def parse_overrides(items: list[str], flag: str = "--pgf") -> dict[str, Any]:
    """Command-line KEY=VALUE pairs as config overrides: values read as Python literals (numbers,
    True/False, None, tuples; true/false in any case are bools too), else kept as strings. Keys
    and the kinds of values are checked by the config they go to."""
    import ast

    overrides = {}
    for item in items:
        if "=" not in item:
            raise SystemExit(f"{flag} takes KEY=VALUE pairs, got {item!r}")
        key, value = item.split("=", 1)
        if value.lower() in ("true", "false"):
            overrides[key] = value.lower() == "true"
            continue
        try:
            overrides[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            overrides[key] = value
    return overrides


def pgf_overrides(parser, items: list[str], fixed: dict[str, Any] | None = None, flag: str = "--pgf") -> dict[str, Any]:
    """`flag` KEY=VALUE pairs of a command line as `PGFConfig` overrides, checked by
    `pgf.make_pgf_config` (with the command's own `fixed` settings) before anything compiles: a bad
    key or value, or a key in `fixed`, is `parser.error` with the reason."""
    from pgf_mjx.guidance.pgf import make_pgf_config  # lazily: a CLI sets its XLA flags before JAX starts

    fixed = fixed or {}
    overrides = parse_overrides(items, flag)
    for key in overrides.keys() & fixed.keys():
        parser.error(f"{flag} {key}: this command always runs with {key}={fixed[key]!r}; drop it")
    try:
        make_pgf_config(**fixed, **overrides)
    except (TypeError, ValueError) as e:
        parser.error(f"{flag}: {e}")
    return overrides
