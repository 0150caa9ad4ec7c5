"""What the command lines share: KEY=VALUE overrides of the configs (`parse_overrides`,
`pgf_overrides`)."""

from __future__ import annotations

from typing import Any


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
