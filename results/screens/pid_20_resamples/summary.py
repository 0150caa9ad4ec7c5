"""Every 200-episode PID (Rule) run of dense 20x20 (Table I's evaluation layouts, seeds 0 and 1)
on the 2-core CPU in one table: the starts as they are, the start headings turned by 1e-6 to
2e-3 rad, noise on the pursuers' rays (with sticky and with log-odds maps), and TF32-rounded products.
For each kind of run: the mean SR, its spread over runs, and one run's binomial standard
deviation; and how many episodes each run shares with the un-nudged run of the same machine.

    python results/screens/pid_20_resamples/summary.py > results/screens/pid_20_resamples/summary.md

The runs were written by `pgf_mjx.sensitivity` (nudges, TF32) and
`results/screens/ray_noise_pid_20_s1/ray_noise.py` (ray noise); the folders are named below.
"""
import json
from pathlib import Path

import numpy as np

S = Path(__file__).resolve().parent.parent  # results/screens


def rows(folder):
    return json.loads((S / folder / "nudge.json").read_text())["rows"]


def nudge_runs(folder, machine):
    out = []
    for r in rows(folder):
        kind = "starts as they are" if r["nudge_rad"] == 0 else ("headings turned 1e-6 rad" if abs(r["nudge_rad"]) < 1e-5 else "headings turned 1-2e-3 rad")
        out.append((kind, f"{folder}, turn {r['nudge_rad']:g}", machine, r["captured"]))
    return out


runs = {0: [], 1: []}  # seed -> (kind, source, machine, captured)
# "A": the machine of the earlier sessions that wrote these; "B": this session's 2-core CPU
runs[0] += nudge_runs("heading_nudge_pid_20", "A")
runs[0] += nudge_runs("heading_nudge_pid_20_s0b", "B")
runs[0].append(("TF32 everywhere", "tf32_pid_20", "A", rows("tf32_pid_20")[0]["captured"]))
runs[1].append(("starts as they are", "tf32_scopes_pid_20_s1/pid_full", "A", rows("tf32_scopes_pid_20_s1/pid_full")[0]["captured"]))
runs[1] += nudge_runs("heading_nudge_pid_20_s1", "B")

def noise_kind(variant: str, switches: dict) -> str:
    """The group of a ray_noise.py run: what its noise does, and which occupancy the maps keep."""
    maps = "log-odds maps" if switches.get("map_odds_hit", 0) else "sticky maps"
    kind = variant.partition(":")[0]
    what = {"full": "exact rays", "gausshit_map": "noise on the map rays' returns only",
            "gauss_lidar": "noise on the wall lidar (no-returns read as hits)"}.get(kind, "spurious returns on the map rays")
    return f"{what}, {maps}"


for f in sorted((S / "ray_noise_pid_20_s1").glob("*_*.json")):
    d = json.loads(f.read_text())
    if d.get("hit_nudge", 0.01) != 0.01:
        continue  # the runs with another belief.HIT_NUDGE (hit0.1_*) are not of the default layer
    runs[1].append((noise_kind(d["variant"], d.get("switches", {})), f"ray_noise_pid_20_s1/{f.name} ({d['variant']})", "B", d["captured"]))
for scope in ("all", "physics", "rays", "lidar_rays", "map_rays", "evader_rays"):
    # left out: other, pursuer_rays (the same or nearly the same outcomes as rays), fov_rays (as full precision)
    runs[1].append(("TF32 (one scope each)", f"tf32_scopes_pid_20_s1/pid_tf32_{scope}", "A",
                    rows(f"tf32_scopes_pid_20_s1/pid_tf32_{scope}")[0]["captured"]))

print("PID (Rule), dense 20x20 Table I layouts, 200 episodes per run, 2-core CPUs (machine A: earlier sessions; "
      "B: this session's). `shared` = captures in common with the un-nudged run of the same seed and machine.\n")
print("| seed | kind | run | machine | SR | shared |\n|---|---|---|---|---|---|")
for seed, rs in runs.items():
    base = {m: np.array(c) for k, _, m, c in rs if k == "starts as they are"}
    for kind, src, m, c in rs:
        c = np.array(c)
        shared = int((c & base[m]).sum()) if m in base else "-"
        print(f"| {seed} | {kind} | {src} | {m} | {100 * c.mean():.1f}% | {shared} |")
print("\n| seed | kind | runs | mean SR | SD over runs | one run's binomial SD |\n|---|---|---|---|---|---|")
for seed, rs in runs.items():
    for kind in dict.fromkeys(k for k, _, _, _ in rs):
        sr = np.array([np.mean(c) for k, _, _, c in rs if k == kind])
        sd = f"{100 * sr.std(ddof=1):.1f}" if len(sr) > 1 else "-"
        print(f"| {seed} | {kind} | {len(sr)} | {100 * sr.mean():.1f}% | {sd} | {100 * np.sqrt(sr.mean() * (1 - sr.mean()) / 200):.1f} |")
big = [np.mean(c) for seed in runs for k, _, _, c in runs[seed] if k == "headings turned 1-2e-3 rad"]
print(f"\nBoth seeds, headings turned 1-2e-3 rad: {len(big)} runs, mean SR {100 * np.mean(big):.1f}%, SD {100 * np.std(big, ddof=1):.1f} points.")
