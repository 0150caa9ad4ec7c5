"""The paired counts of README.md here, from the anatomy runs of run_cpu.sh: each row against its 4 m run (episodes
captured at that range only / at 4 m only), and PGF-MAPPO against PID and against Euclidean at each range.

    python results/screens/evader_range/summarize.py
"""

import json
from pathlib import Path

from pgf_mjx.evaluate import pair_counts

HERE = Path(__file__).resolve().parent
RUNS = {"PGF-MAPPO + line_of_sight, chunk 2": "pgf_mappo_chunk2_los", "PID (Rule)": "pid",
        "Euclidean, chunk 2": "euclidean_chunk2"}
RANGES = (4, 3, 2)


def captured(name: str, metres: int) -> list[bool]:
    data = json.loads((HERE / f"{name}_20_dev_s11_e200_range{metres}.json").read_text())
    return [e["outcome"] == "captured" for e in data["episodes"]]


def fmt(c: dict) -> str:
    return f"{c['only_method']} / {c['only_reference']}, p = {c['mcnemar_p']:.2g}"


cap = {label: {m: captured(name, m) for m in RANGES} for label, name in RUNS.items()}
print("| policy | range | SR | against 4 m: this range only / 4 m only |\n|---|---|---|---|")
for label, by in cap.items():
    for m in RANGES:
        rel = "-" if m == 4 else fmt(pair_counts(by[4], by[m]))
        print(f"| {label} | {m} m | {100 * sum(by[m]) / len(by[m]):.1f}% | {rel} |")
pgf = "PGF-MAPPO + line_of_sight, chunk 2"
print("\n| range | PGF-MAPPO only / PID only | PGF-MAPPO only / Euclidean only |\n|---|---|---|")
for m in RANGES:
    print(f"| {m} m | {fmt(pair_counts(cap['PID (Rule)'][m], cap[pgf][m]))} "
          f"| {fmt(pair_counts(cap['Euclidean, chunk 2'][m], cap[pgf][m]))} |")
