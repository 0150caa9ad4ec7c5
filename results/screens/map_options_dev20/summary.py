"""The map options of the belief layer (log-odds occupancy, hit margin) and the range-sensor error
model (`lidar.noisy_ranges`) on the dense 20x20 dev layouts: one folder per run, each written by

    python -m pgf_mjx.evaluate --methods METHOD [--checkpoints checkpoints/ft20] --sizes 20 \\
        --layout-set dev --episodes N [--switch METHOD:KEY=VALUE ...] --out results/screens/map_options_dev20/NAME

(the switches of each run are in its table1.json). This prints the table of them, with the captures
each run shares with the same method's run without switches on the same starts:

    python results/screens/map_options_dev20/summary.py > results/screens/map_options_dev20/summary.md
"""
import contextlib
import csv
import dataclasses
import io
import json
from pathlib import Path

import numpy as np

with contextlib.redirect_stdout(io.StringIO()):  # MJX's import notes would land in the table
    from pgf_mjx.pgf import PGFConfig

HERE = Path(__file__).parent


def captured(folder: Path) -> np.ndarray:
    with open(folder / "episodes.csv") as f:
        return np.array([r["captured"] == "True" for r in csv.DictReader(f)])


# the switches this screen is about; a method's own (PGF-MAPPO's guidance, allocator, ...) are left out
MAP_KEYS = ("hit_margin", "map_odds_hit", "map_odds_cap", "map_range_noise", "map_spurious", "map_noise_no_returns")
DEFAULTS = {f.name: f.default for f in dataclasses.fields(PGFConfig) if f.name in MAP_KEYS}


def map_switches(row: dict) -> dict:
    """The row's map switches away from the layer's defaults (a policy saved since the trainer
    learned `map_odds_hit` records its own, 0 for the sticky maps it was trained on)."""
    return {k: v for k, v in row["switches"].items() if k in MAP_KEYS and v != DEFAULTS[k]}


runs = []
for folder in sorted(p for p in HERE.iterdir() if (p / "table1.json").exists()):
    t = json.loads((folder / "table1.json").read_text())
    row = t["rows"][0]
    runs.append((folder.name, row, t["device"], captured(folder)))
# a run pairs with its method's run without switches on the same starts (evaluate's starts hash
# of layouts, spawns, headings and evader keys, as `evaluate.paired` pairs them)
base = {(row["method"], row["starts"]): c for _, row, _, c in runs if not map_switches(row)}
print("| run | method | switches | episodes | SR (95% CI) | mean / median steps | shared with no switches | device |")
print("|---|---|---|---|---|---|---|---|")
for name, row, device, c in sorted(runs, key=lambda r: (r[1]["method"] != "pid", r[1]["method"], len(r[3]), bool(map_switches(r[1])), r[0])):
    sw = ", ".join(f"{k}={v}" for k, v in sorted(map_switches(row).items())) or "none"
    lo, hi = row["sr_ci95"]
    b = base.get((row["method"], row["starts"]))
    shared = int((c & b).sum()) if b is not None else "-"
    steps = f"{row['mean_steps']:.0f} / {row['median_steps']:.0f}" if row["mean_steps"] is not None else "-"
    print(f"| {name} | {row['label']} | {sw} | {len(c)} | {100 * row['sr']:.1f}% ({100 * lo:.0f}-{100 * hi:.0f}) | {steps} | {shared} | {device} |")
