"""Training curves per curriculum stage from one or more metrics.csv files (the paper's training figure).

    python train/plot_curves.py results/train/pgf_mappo_metrics.csv --labels PGF-MAPPO --out results/train/pgf_mappo_curves.png

Top: the episode return (team mean of the composite reward) of the episodes that ended in each
update; middle: capture rate; bottom: mean episode length in steps. Stages are shaded (of the
first file).
"""

from __future__ import annotations

import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read(path: str) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} has no rows")
    return {k: np.array([float(r[k]) for r in rows]) for k in ("env_steps", "stage", "episode_return", "capture_rate", "episode_length")}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("metrics", nargs="+")
    p.add_argument("--labels", nargs="+", default=None)
    p.add_argument("--out", required=True)
    p.add_argument("--smooth", type=int, default=5, help="moving-average window (updates)")
    args = p.parse_args(argv)
    labels = args.labels or args.metrics
    if len(labels) != len(args.metrics):
        p.error("give one label per metrics file")
    runs = [read(m) for m in args.metrics]
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    first = runs[0]
    edges = np.flatnonzero(np.diff(first["stage"])) + 1
    bounds = np.concatenate([[0], first["env_steps"][edges - 1], [first["env_steps"][-1]]]) / 1e6
    for ax in axes:
        for s in range(len(bounds) - 1):
            ax.axvspan(bounds[s], bounds[s + 1], color=f"C{s}", alpha=0.08, lw=0)
    stages = [int(first["stage"][0])] + [int(first["stage"][e]) for e in edges]
    for s in range(len(bounds) - 1):
        axes[0].text((bounds[s] + bounds[s + 1]) / 2, 1.02, f"S{stages[s] + 1}", transform=axes[0].get_xaxis_transform(),
                     ha="center", va="bottom", fontsize=8)
    for run, label in zip(runs, labels):
        x = run["env_steps"] / 1e6
        for ax, key in zip(axes, ("episode_return", "capture_rate", "episode_length")):
            y = run[key]
            ok = np.isfinite(y)
            k = max(1, args.smooth)
            ys = np.convolve(y[ok], np.ones(k) / k, mode="valid") if ok.sum() >= k else y[ok]
            ax.plot(x[ok][len(x[ok]) - len(ys):], ys, label=label)
    axes[0].set_ylabel("episode return")
    axes[0].set_title("curriculum stages S1-S5 shaded", fontsize=9, pad=14)
    axes[1].set_ylabel("capture rate")
    axes[2].set_ylabel("episode length (steps)")
    axes[2].set_xlabel("env steps (millions)")
    axes[0].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
