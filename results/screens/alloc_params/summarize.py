"""summary.md of the allocation-settings screen, from the evaluation folders `gpu_alloc.sh` and `gpu_gain.sh` wrote:

    python results/screens/alloc_params/summarize.py      # writes results/screens/alloc_params/summary.md

Every row is paired episode for episode (exact McNemar) with the default row of its own process (same starts).
"""

from __future__ import annotations

import json
from pathlib import Path

from pgf_mjx.evaluate import pair_runs, pair_text

HERE = Path(__file__).resolve().parent
GPU = HERE / "gpu"
FOLDERS = {  # folder: (script, dev starts seed)
    "dev_a": ("gpu_alloc.sh", 0), "dev_b": ("gpu_alloc.sh", 0),
    "dev_gain_s0": ("gpu_gain.sh", 0), "dev_gain_s1": ("gpu_gain.sh", 1),
}


def main() -> None:
    lines = ["# The allocation's settings at evaluation, chunk-2 PGF-MAPPO + line_of_sight, 1000 dev episodes of 20x20",
             "", "No GPU autotuning. Each row against the default row (`los_c2`) of its own process, same starts.", "",
             "| setting | dev seed | SR | default SR | both / default only / setting only, McNemar p | script | card |",
             "|---|---|---|---|---|---|---|"]
    for folder, (script, seed) in FOLDERS.items():
        rows = json.loads((GPU / folder / "table1.json").read_text())["rows"]
        for r in rows:
            if r["method"] == "los_c2":
                continue
            ref, row, p = pair_runs((GPU / folder, "los_c2"), (GPU / folder, r["method"]))
            setting = ", ".join(f"{k}={v}" for k, v in row["switches"].items() if ref["switches"].get(k) != v)
            lines.append(f"| {setting} | {seed} | {100 * row['sr']:.1f}% | {100 * ref['sr']:.1f}% | {pair_text(p)} | "
                         f"`{script}` | {row['device']} |")
    (HERE / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
