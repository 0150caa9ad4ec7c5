"""summary.md of the lanes (sweep allocator) screen, from the evaluation folders `gpu_lanes.sh` wrote:

    python results/screens/lanes/summarize.py      # writes results/screens/lanes/summary.md

Every lanes row is paired episode for episode (exact McNemar) with the same controller under the default allocator
on the same starts: PID against `results/screens/ring/gpu/dev_pid_dfa` (the same command without the switch), each
policy against its dfa row of the same process.
"""

from __future__ import annotations

from pathlib import Path

from pgf_mjx.evaluate import pair_runs, pair_text

HERE = Path(__file__).resolve().parent
PAIRS = [  # (reference folder, method), (folder, method): 1000 dev episodes of 20x20
    ((HERE.parent / "ring" / "gpu" / "dev_pid_dfa", "pid"), (HERE / "gpu" / "dev_pid_lanes", "pid")),
    ((HERE / "gpu" / "dev_los", "los_c2"), (HERE / "gpu" / "dev_los", "los_c2_lanes")),
    ((HERE / "gpu" / "dev_euclid", "euclid_c2"), (HERE / "gpu" / "dev_euclid", "euclid_c2_lanes")),
]


def main() -> None:
    lines = ["# allocator=lanes at evaluation: 1000 dev episodes of 20x20, no GPU autotuning (`gpu_lanes.sh`)", "",
             "| controller | dfa SR (digest) | lanes SR (digest) | both / dfa only / lanes only, McNemar p | card |",
             "|---|---|---|---|---|"]
    for (rf, rm), (f, m) in PAIRS:
        ref, row, p = pair_runs((rf, rm), (f, m))
        lines.append(f"| {rm} | {100 * ref['sr']:.1f}% (`{ref['episodes_digest'][:8]}`) | {100 * row['sr']:.1f}% "
                     f"(`{row['episodes_digest'][:8]}`) | {pair_text(p)} | {row['device']} |")
    (HERE / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
