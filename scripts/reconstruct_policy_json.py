"""Adds the records of `pgf_mjx.learn.checkpoint.save_policy` to policy.json files written before
they existed (the committed checkpoints), reconstructed from git history. Not installed.

    python scripts/reconstruct_policy_json.py            # the committed policies under checkpoints/
    python scripts/reconstruct_policy_json.py --check    # exit 1 if a file would change
    python scripts/reconstruct_policy_json.py RUN_DIR --commit COMMIT   # another policy folder

For each policy folder: `trained_at` is the commit that added or last changed its policy.msgpack
(`git log -1 -- DIR/policy.msgpack`, or --commit); the package as it was at that commit is
extracted to a temporary folder, and that commit's own `mappo.make_env` builds the training env's
configs from the recorded training config (`PursuitEnv` and `PGFEnv` stubbed: nothing is compiled).
Written: `env_config`, `layer_config` (that commit's `EnvConfig` and `PGFConfig`, every field),
`train_config` (that commit's `TrainConfig` of the recorded `config`, which stays), `version`
(that commit's `pgf_mjx.__version__`), `sha256` of policy.msgpack (never rewritten),
`layer: "earlier"` and a `layer_note`. Everything the file had stays, in its order.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ("checkpoints/pgf_mappo", "checkpoints/euclidean", "checkpoints/vanilla_mappo", "checkpoints/mappo_rnd",
             "checkpoints/chunk2/los/pgf_mappo", "checkpoints/chunk2/euclidean")
ADDED = ("layer", "version", "trained_at", "sha256", "train_config", "env_config", "layer_config", "layer_note")

# run in the extracted package of the commit: its training env's configs for the recorded config
CHILD = r"""
import dataclasses, importlib, json, sys
import pgf_mjx
assert pgf_mjx.__file__.startswith(sys.argv[1]), pgf_mjx.__file__  # that commit's package, not today's
def first(*names):
    for name in names:
        try:
            return importlib.import_module(name)
        except ImportError:
            pass
    raise ImportError(names)
mappo = first("pgf_mjx.mappo", "pgf_mjx.learn.mappo")
envmod = first("pgf_mjx.env", "pgf_mjx.sim.env")
pgfmod = first("pgf_mjx.pgf", "pgf_mjx.guidance.pgf")
TrainConfig = mappo.TrainConfig
envmod.PursuitEnv = lambda cfg: cfg  # make_env imports them at call time: configs only, nothing compiled
pgfmod.PGFEnv = lambda env_cfg, layer_cfg: (env_cfg, layer_cfg)
recorded = json.load(sys.stdin)
cfg = TrainConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in recorded.items()})
env_cfg, layer_cfg = mappo.make_env(cfg)
def plain(x):
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    return [plain(v) for v in x] if isinstance(x, (list, tuple)) else x
with open(sys.argv[2], "w") as f:  # not stdout: imports may print there
    json.dump({"version": pgf_mjx.__version__, "train_config": plain(dataclasses.asdict(cfg)),
               "env_config": plain(dataclasses.asdict(env_cfg)), "layer_config": plain(dataclasses.asdict(layer_cfg))}, f)
"""


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True).stdout.strip()


def at_commit(commit: str, recorded: dict, cache: dict[str, Path], tmp: Path) -> dict:
    """The child's records for `recorded` (a policy.json's `config`) with the package of `commit`."""
    if commit not in cache:
        folder = tmp / commit
        folder.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", commit, "pgf_mjx"],
                                 capture_output=True, check=True).stdout
        tar = folder / "pkg.tar"
        tar.write_bytes(archive)
        with tarfile.open(tar) as t:
            t.extractall(folder)
        cache[commit] = folder
    folder = cache[commit]
    result = folder / "records.json"
    out = subprocess.run([sys.executable, "-c", CHILD, str(folder), str(result)], input=json.dumps(recorded), cwd=folder,
                         capture_output=True, text=True, env={"PATH": "/usr/bin:/bin", "HOME": str(tmp), "PYTHONPATH": str(folder),
                                                              "JAX_PLATFORMS": "cpu"})
    if out.returncode:
        raise RuntimeError(f"reconstructing at {commit} failed:\n{out.stderr}")
    return json.loads(result.read_text())


def note(commit: str, config: dict) -> str:
    text = (f"env_config and layer_config were not recorded at training time: they are reconstructed "
            f"(scripts/reconstruct_policy_json.py) as the training env that the package at {commit[:12]} "
            "(trained_at: the commit that added this policy.msgpack; the run used that code or code just before it) "
            "builds from the recorded config, i.e. that commit's EnvConfig and PGFConfig defaults with the recorded "
            "switches and training arena. The guidance layer has changed since, in code and not only in config, so "
            "today's layer with these settings is not the layer this policy was trained on (layer: earlier).")
    if config.get("init_policy"):
        text += (f" Fine-tuned from {config['init_policy']} (that policy's files are in git history before "
                 "checkpoints/ft20 was removed).") if "ft20" in config["init_policy"] else \
            f" Fine-tuned from {config['init_policy']}."
    return text


def rebuilt(folder: Path, commit: str | None, cache: dict, tmp: Path) -> tuple[str, str]:
    """(old text, new text) of folder/policy.json."""
    old_text = (folder / "policy.json").read_text()
    info = json.loads(old_text)
    rel = folder.resolve().relative_to(ROOT).as_posix() if folder.resolve().is_relative_to(ROOT) else str(folder)
    commit = commit or git("log", "--format=%H", "-1", "--", f"{rel}/policy.msgpack")
    if not commit:
        raise SystemExit(f"{folder}/policy.msgpack is not in git history: pass --commit (the code it was trained with)")
    commit = git("rev-parse", f"{commit}^{{commit}}")
    rec = at_commit(commit, info["config"], cache, tmp)
    if rec["train_config"] != info["config"]:
        diff = {k: (info["config"].get(k), v) for k, v in rec["train_config"].items() if info["config"].get(k) != v}
        raise SystemExit(f"{folder}: the recorded config is not that commit's TrainConfig ({diff}); wrong --commit?")
    kept = {k: v for k, v in info.items() if k not in ADDED}
    new = {**kept, "layer": "earlier", "version": rec["version"], "trained_at": commit,
           "sha256": hashlib.sha256((folder / "policy.msgpack").read_bytes()).hexdigest(),
           "train_config": rec["train_config"], "env_config": rec["env_config"], "layer_config": rec["layer_config"],
           "layer_note": note(commit, info["config"])}
    return old_text, json.dumps(new, indent=1) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="*", help="policy folders (default: the committed ones)")
    parser.add_argument("--commit", help="the commit the policy was trained at (default: git log of its policy.msgpack)")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file would change")
    args = parser.parse_args(argv)
    folders = [Path(f) for f in args.folders] or [ROOT / f for f in COMMITTED]
    changed = []
    with tempfile.TemporaryDirectory() as tmp:
        cache: dict[str, Path] = {}
        for folder in folders:
            old, new = rebuilt(folder, args.commit, cache, Path(tmp))
            if old != new:
                changed.append(folder)
                if not args.check:
                    (folder / "policy.json").write_text(new)
            print(f"{folder}: {'unchanged' if old == new else 'would change' if args.check else 'written'}")
    return 1 if args.check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
