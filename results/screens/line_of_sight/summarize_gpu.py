"""Tables of the line-of-sight GPU calls (gpu_los.sh, gpu_los_seeds.sh, gpu_los_full.sh, gpu_los_recipe_seed.sh,
gpu_chunk2.sh, gpu_chunk3.sh),
paired episode for episode across their result folders with an exact McNemar test; writes gpu/summary.md.

    python results/screens/line_of_sight/summarize_gpu.py

A pair is made only between rows with the same starts hash (the same maps, spawns and keys)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from scipy import stats

from pgf_mjx.evaluate import mcnemar_p, pair_counts

HERE = Path(__file__).resolve().parent
GPU = HERE / "gpu"
ROOT = HERE.parents[2]
POINT = ROOT / "results/screens/point_scratch"  # stop-30 H200 calls: the same ft20 policies, same starts


def rows(folder: Path) -> dict:
    """{(method, size): table1 row} of a result folder."""
    return {(r["method"], r["size"]): r for r in json.loads((folder / "table1.json").read_text())["rows"]}


def device(folder: Path) -> str:
    d = json.loads((folder / "table1.json").read_text())["device"]
    return (d if isinstance(d, str) else ", ".join(d)).removeprefix("gpu:")


def episodes(folder: Path, method: str, size: int) -> list[tuple[bool, int]]:
    """(captured, steps) of each episode of a row, in episode order."""
    eps = [r for r in csv.DictReader((folder / "episodes.csv").open()) if r["method"] == method and int(r["size"]) == size]
    eps.sort(key=lambda r: int(r["episode"]))
    return [(r["captured"] == "True", int(r["steps"])) for r in eps]


def captures(folder: Path, method: str, size: int) -> list[bool]:
    return [c for c, _ in episodes(folder, method, size)]


def row(folder: Path, method: str, size: int, name: str | None = None) -> tuple:
    r = rows(folder)[(method, size)]
    return name or method, folder, method, size, r


def fmt_sr(r: dict) -> str:
    lo, hi = r["sr_ci95"]
    return f"{100 * r['sr']:.1f}% ({100 * lo:.0f}-{100 * hi:.0f})"


def fmt_pair(c: dict) -> str:
    """'both / reference only / method only, p' of `evaluate.pair_counts`."""
    return f"{c['both']} / {c['only_reference']} / {c['only_method']}, p = {c['mcnemar_p']:.2g}"


def counts(a: tuple, b: tuple) -> dict:
    """`evaluate.pair_counts` of two rows on the same starts."""
    (_, fa, ma, sa, ra), (_, fb, mb, sb, rb) = a, b
    if ra["starts"] != rb["starts"]:
        raise ValueError(f"{fa.name}:{ma} and {fb.name}:{mb} ran on different starts ({ra['starts']} vs {rb['starts']})")
    return pair_counts(captures(fa, ma, sa), captures(fb, mb, sb))


def pool(cs: list[dict]) -> dict:
    """Several `evaluate.pair_counts` summed into one (seeds or runs taken as fixed), p recomputed."""
    n = {k: sum(c[k] for c in cs) for k in ("episodes", "both", "only_reference", "only_method", "neither")}
    return {**n, "mcnemar_p": mcnemar_p(n["only_reference"], n["only_method"])}


def pair(a: tuple, b: tuple) -> str:
    """'both / a only / b only, p' of two rows on the same starts."""
    return fmt_pair(counts(a, b))


def table(title: str, lines: list[tuple], ref: tuple | None, note: str = "") -> list[str]:
    out = [f"## {title}", ""]
    if note:
        out += [note, ""]
    out += [f"| policy / setting | result folder (card) | SR (95% CI) | mean / median capture steps | "
            f"paired vs {ref[0] if ref else '-'}: both / ref only / this only, McNemar p |", "|---|---|---|---|---|"]
    for ln in lines:
        name, folder, method, size, r = ln
        rel = folder.relative_to(ROOT).as_posix()
        p = "-" if ref is None or ln is ref else pair(ref, ln)
        out.append(f"| {name} | `{rel}` ({device(folder)}) | {fmt_sr(r)} | {r['mean_steps']:.0f} / {r['median_steps']:.0f} | {p} |")
    return out + [""]


def differing(a: tuple, b: tuple) -> int:
    """How many episodes of two rows on the same episodes differ in outcome or length."""
    ea, eb = episodes(a[1], a[2], a[3]), episodes(b[1], b[2], b[3])
    if len(ea) != len(eb):
        raise ValueError(f"{a[1].name}:{a[2]} and {b[1].name}:{b[2]} have {len(ea)} and {len(eb)} episodes")
    return sum(x != y for x, y in zip(ea, eb))


def identical(a: tuple, b: tuple) -> bool:
    """Whether two rows have the same outcome and length in every episode."""
    return episodes(a[1], a[2], a[3]) == episodes(b[1], b[2], b[3])


def training(name: str, seed: int) -> dict:
    """summary.json of the GPU training folder `name`, which must be a finished 12,582,912-step run of `seed`."""
    t = json.loads((GPU / name / "summary.json").read_text())
    if t["config"]["seed"] != seed or t["env_steps"] != 12582912 or not t["finished"]:
        raise ValueError(f"{name} is not a finished 12,582,912-step run of seed {seed}")
    return t


def recipe_seeds(base: tuple, los0: tuple, short: list[tuple]) -> list[str]:
    """Section 8: the full recipe with and without line_of_sight over training seeds 0-2 (gpu_los_recipe_seed.sh),
    and the seed-level tests over these and section 2's short fine-tunes."""
    md = ["## 8. The full recipe over training seeds, with line_of_sight and without (`gpu_los_recipe_seed.sh`)", "",
          "Each call trains one policy with train/ft20.sh's command (from `checkpoints/pgf_mappo`, 12,582,912 steps; "
          "`MODE=los` adds line_of_sight=true, `MODE=cell` trains without it) at training seed SEED, then evaluates "
          "it on the 1000 dev episodes beside the two committed ft20 PGF-MAPPO policies. Seed 0 is the committed pair "
          "(`checkpoints/ft20/pgf_mappo`, trained without it, and `checkpoints/ft20/los/pgf_mappo`). All four calls "
          "ran on one H200 machine, held warm between them.", "",
          "| training seed | with line_of_sight | without | paired (both / without only / with only) | "
          "training: with / without (env-steps/s) |", "|---|---|---|---|---|"]
    diffs = [("short", int(s), 100 * (row(dev, los, 20)[4]["sr"] - row(dev, cell, 20)[4]["sr"])) for s, dev, los, cell, _ in short]
    cs = []
    for s in (0, 1, 2):
        if s == 0:
            a, b, speed = los0, base, "`train_los_full/` / an earlier session"
        else:
            a, b = row(GPU / f"dev_recipe_los_s{s}", f"los_s{s}", 20), row(GPU / f"dev_recipe_cell_s{s}", f"cell_s{s}", 20)
            tr = [training(f"train_{m}_s{s}", s) for m in ("los", "cell")]
            speed = " / ".join(f"{t['env_steps_per_s']:,.0f}" for t in tr)
        c = counts(b, a)
        cs.append(c)
        diffs.append(("full", s, 100 * (a[4]["sr"] - b[4]["sr"])))
        md.append(f"| {s} | {fmt_sr(a[4])} | {fmt_sr(b[4])} | {fmt_pair(c)} | {speed} |")
    d = [x for _, _, x in diffs]
    t = stats.ttest_1samp(d, 0.0)
    sign = stats.binomtest(sum(x > 0 for x in d), len(d)).pvalue
    full = [x for k, _, x in diffs if k == "full"]
    pooled = pool(cs)
    md += ["", f"- Pooled over the three seeds' dev episodes: without only {pooled['only_reference']}, with only "
           f"{pooled['only_method']}, McNemar p = {pooled['mcnemar_p']:.2g} (seeds treated as fixed).",
           f"- Training seed as the unit: the full recipe's differences (with - without) are "
           f"{', '.join(f'{x:+.1f}' for x in full)} points (mean {sum(full) / len(full):+.1f}). With section 2's short "
           f"fine-tunes ({', '.join(f'{x:+.1f}' for k, _, x in diffs if k == 'short')}), {sum(x > 0 for x in d)} of "
           f"{len(d)} seeded pairs favour line_of_sight: sign test p = {sign:.2g}; one-sample t-test of the "
           f"{len(d)} differences, mean {sum(d) / len(d):+.1f} points, t = {t.statistic:.2f}, p = {t.pvalue:.2g}.", ""]
    folders = sorted(HERE.glob("recipe_seeds_dev_cpu_s*"))
    cpu_seeds = [int(f.name.rsplit("_s", 1)[1]) for f in folders]
    md += ["### The same six policies on the 2-core CPU (400 dev episodes per starts seed)", "",
           f"Seed 0's rows are section 7's `ft20_los_dev_cpu_s*/`; seeds 1-2 ran in "
           f"{', '.join(f'`{f.name}/`' for f in folders)} (`python -m pgf_mjx.evaluate --methods los_s1 cell_s1 los_s2 "
           "cell_s2 --policy NAME=FOLDER ... --sizes 20 --layout-set dev --episodes 400 --seed SEED`, the GPU runs' "
           "policies). Other starts than the GPU rows'.", "",
           "| training seed | starts seed | with line_of_sight | without | paired (both / without only / with only) |",
           "|---|---|---|---|---|"]
    by_seed = {}
    for s in (0, 1, 2):
        for seed, cpu in zip(cpu_seeds, folders):
            cpu0 = HERE / f"ft20_los_dev_cpu_s{seed}"
            (fa, ma), (fb, mb) = ((cpu0, "pgf_ft20_los"), (cpu0, "pgf_ft20")) if s == 0 else ((cpu, f"los_s{s}"), (cpu, f"cell_s{s}"))
            a, b = row(fa, ma, 20), row(fb, mb, 20)
            c = counts(b, a)
            by_seed.setdefault(s, []).append(c)
            md.append(f"| {s} | {seed} | {fmt_sr(a[4])} | {fmt_sr(b[4])} | {fmt_pair(c)} |")
    per_seed = [pool(v) for v in by_seed.values()]
    pooled = pool(per_seed)
    gains = [100 * (c["only_method"] - c["only_reference"]) / c["episodes"] for c in per_seed]
    md += ["", f"Differences (with - without) per training seed, over its {len(folders)} starts seeds: "
           f"{', '.join(f'{x:+.1f}' for x in gains)} "
           f"points; pooled, without only {pooled['only_reference']}, with only "
           f"{pooled['only_method']}, McNemar p = {pooled['mcnemar_p']:.2g} (seeds fixed).", ""]
    t1 = HERE / "recipe_seeds_table1_20_cpu"
    md += ["### The same six policies on the Table I 20x20 maps, 2-core CPU (200 episodes each)", "",
           "Seed 2's line-of-sight policy was run first (`los_s2_table1_20_cpu/`), as the best on the GPU's dev "
           "episodes and on the CPU's seed 12 (the only CPU dev seed that had run); the other three of seeds 1-2 "
           f"then in `{t1.name}/` (`python -m pgf_mjx.evaluate --methods los_s1 cell_s1 cell_s2 --policy NAME=FOLDER "
           "... --sizes 20 --episodes 200`); seed 0's are section 7's.", "",
           "| training seed | with line_of_sight | without | paired (both / without only / with only) |", "|---|---|---|---|"]
    cs = []
    for s, a, b in ((0, row(HERE / "ft20_los_table1_20_cpu", "pgf_ft20_los", 20), row(HERE / "ft20_table1_20_cpu", "pgf_ft20", 20)),
                    (1, row(t1, "los_s1", 20), row(t1, "cell_s1", 20)),
                    (2, row(HERE / "los_s2_table1_20_cpu", "los_s2", 20), row(t1, "cell_s2", 20))):
        c = counts(b, a)
        cs.append(c)
        md.append(f"| {s} | {fmt_sr(a[4])} | {fmt_sr(b[4])} | {fmt_pair(c)} |")
    pooled = pool(cs)
    md += ["", f"Pooled: without only {pooled['only_reference']}, with only {pooled['only_method']}, "
           f"McNemar p = {pooled['mcnemar_p']:.2g} "
           "(seeds fixed). The policy files of seeds 1-2 are not committed.", ""]
    ref = {m: row(GPU / "dev_recipe_los_s1", m, 20) for m in ("pgf_ft20", "los_s0")}
    if not (identical(ref["pgf_ft20"], base) and identical(ref["los_s0"], los0)):
        raise ValueError("dev_recipe_los_s1's committed rows differ from section 3's H200 call (dev_full)")
    md += ["### The same policies, starts and code in four calls on one warm H200", "",
           "| call | ft20 PGF-MAPPO | ft20 recipe + line_of_sight | episodes differing from the first call (outcome or steps) |",
           "|---|---|---|---|"]
    for call in ("los_s1", "cell_s1", "los_s2", "cell_s2"):
        f = GPU / f"dev_recipe_{call}"
        rs = {m: row(f, m, 20) for m in ref}
        md.append(f"| `dev_recipe_{call}` | {fmt_sr(rs['pgf_ft20'][4])} | {fmt_sr(rs['los_s0'][4])} | "
                  f"{differing(rs['pgf_ft20'], ref['pgf_ft20'])} / {differing(rs['los_s0'], ref['los_s0'])} |")
    md += ["", "The third call's two committed rows differ from the other three calls' in a few dozen episodes; the "
           "other three agree exactly with each other and with section 3's H200 call. Same machine, card, wheels, "
           "code and inputs, so the variation comes from each process's compilation. XLA documents GPU autotuning "
           "of GEMM fusions, which times candidate kernels at compile time and can pick different ones run to run, "
           "as nondeterministic. That is the likely cause here, and for section 6's H100. It was not tested: no "
           "device time was left. Each row is still a valid draw of its episodes. Compare rows of one call, or "
           "rows shown to agree.", ""]
    return md


def chunk_lines(name: str, pgf: tuple[tuple, tuple], euc: tuple[tuple, tuple] | None) -> list[str]:
    """Section 9's rows of one episode set: PGF-MAPPO's chunk 1 and 2 rows `pgf`, Euclidean's `euc` where they ran,
    and chunk 2 of the two paired."""
    n = f"{name} ({pgf[1][4]['episodes']})"
    out = [f"| {n} | PGF-MAPPO + line_of_sight | {fmt_sr(pgf[0][4])} | {fmt_sr(pgf[1][4])} | {pair(*pgf)} |"]
    if euc:
        out += [f"| {n} | Euclidean | {fmt_sr(euc[0][4])} | {fmt_sr(euc[1][4])} | {pair(*euc)} |",
                f"| {n} | chunk 2: Euclidean vs PGF-MAPPO (both / Euclidean only / PGF only) | | | {pair(euc[1], pgf[1])} |"]
    return out


def run_lines(name: str, folder: Path, size: int) -> list[str]:
    """`chunk_lines` of one run of los_s0 los_c2 [euclid_ft20 euclid_c2] (gpu_chunk2.sh's method names)."""
    euc = (row(folder, "euclid_ft20", size), row(folder, "euclid_c2", size)) if ("euclid_c2", size) in rows(folder) else None
    return chunk_lines(name, (row(folder, "los_s0", size), row(folder, "los_c2", size)), euc)


def chunks() -> list[str]:
    """Section 9: a second 12M-step chunk of the 20x20 fine-tune for PGF-MAPPO with line_of_sight and, where the
    call had time for it, for Euclidean (gpu_chunk2.sh), beside their first chunks on Table I and dev."""
    tr = {m: training(f"train_{m}", 1) for m in ("los_c2", "euclid_c2") if (GPU / f"train_{m}").exists()}
    sets = [(name, GPU / folder, size) for name, folder, size in (
        ("dev 20x20", "dev_chunk2", 20), ("Table I 20x20", "table1_chunk2", 20),
        ("Table I 15x15", "table1_chunk2_15_10", 15), ("Table I 10x10", "table1_chunk2_15_10", 10))
        if (GPU / folder).exists()]
    md = ["## 9. A second 12M-step chunk of the 20x20 fine-tune (`gpu_chunk2.sh`)", "",
          "train/ft20.sh's second-chunk recipe (`FT_FROM`, `FT_SEED=1`): 12,582,912 more steps on the 20x20 dev bank "
          "1000-1063, from `checkpoints/ft20/los/pgf_mappo` (+ line_of_sight=true) and, where it ran, from "
          "`checkpoints/ft20/euclidean`; chunk 1 of each is its committed policy (12,582,912 steps from its Table I "
          "policy). Training: " + "; ".join(f"{m} {t['wall_s']:.0f} s at {t['env_steps_per_s']:,.0f} env-steps/s"
                                            for m, t in tr.items()) + f" (`gpu/train_*_c2/`), {device(sets[0][1])}.", "",
          "| episodes | policy | chunk 1 | chunk 2 | paired (both / chunk 1 only / chunk 2 only) |", "|---|---|---|---|---|"]
    for name, folder, size in sets:
        md += run_lines(name, folder, size)
    t1 = GPU / "table1_chunk2"
    if t1.exists():  # the chunk-1 rows beside the same policies' Table I rows of earlier calls
        same = [f"{m} vs `{ref.relative_to(ROOT)}` ({device(ref)}): {differing(row(t1, m, 20), row(ref, rm, 20))} of "
                f"{rows(t1)[(m, 20)]['episodes']} episodes differ"
                for m, ref, rm in (("los_s0", GPU / "eval_full", "los_full"), ("euclid_ft20", POINT / "ev20_b", "euclidean_ft20"))
                if (m, 20) in rows(t1)]
        md += ["", "Chunk 1's Table I 20x20 rows in this call (" + device(t1) + ") against the earlier calls': "
               + "; ".join(same) + " (outcome or steps)."]
    cpu = [(name, HERE / pgf1, HERE / pgf2, HERE / euc) for name, pgf1, pgf2, euc in (
        ("dev 20x20, starts seed 12", "ft20_los_dev_cpu_s12", "chunk2_dev_cpu_s12", "chunk2_euclid_dev_cpu_s12"),
        ("Table I 20x20", "ft20_los_table1_20_cpu", "chunk2_table1_20_cpu", "chunk2_euclid_table1_20_cpu"))
        if (HERE / pgf2).exists()]
    if cpu:
        md += ["", "### The same policies on the 2-core CPU", "",
               "CPU rollouts are other draws of the same starts' dynamics (section 7). Chunk 1 of PGF-MAPPO is section 7's "
               "CPU rows; the rest ran here with the GPU run's policies (`python -m pgf_mjx.evaluate --methods los_c2 | "
               "euclid_ft20 euclid_c2 --policy NAME=DIR ... --sizes 20 [--layout-set dev --episodes 400 --seed 12 | "
               "--episodes 200]`; Table I 15x15: the four policies in one run, `--sizes 15 --episodes 200`, chunk 1 included; "
               "the chunk-2 policies are checkpoints/chunk2/{los/pgf_mappo,euclidean}).", "",
               "| episodes | policy | chunk 1 | chunk 2 | paired (both / chunk 1 only / chunk 2 only) |", "|---|---|---|---|---|"]
        pgf = []
        for name, pgf1, pgf2, euc in cpu:
            a, b = row(pgf1, "pgf_ft20_los", 20), row(pgf2, "los_c2", 20)
            pgf.append(counts(a, b))
            md += chunk_lines(name, (a, b), (row(euc, "euclid_ft20", 20), row(euc, "euclid_c2", 20)) if euc.exists() else None)
        if len(pgf) > 1:
            md.append(f"| pooled ({sum(c['episodes'] for c in pgf)}) | PGF-MAPPO + line_of_sight | | | {fmt_pair(pool(pgf))} |")
        t15 = HERE / "chunk2_table1_15_cpu"  # all four policies in one run
        if t15.exists():
            md += run_lines("Table I 15x15", t15, 15)
    return md + [""]

def third_chunk() -> list[str]:
    """Section 10: a third 12M-step chunk of PGF-MAPPO + line_of_sight (gpu_chunk3.sh), and the same Table I 20x20
    evaluation in other processes (../gpu_determinism/: with XLA's GPU autotuning as shipped and without it)."""
    t = training("train_los_c3", 2)
    dev2, dev3, t3, t15 = (GPU / f for f in ("dev_chunk2", "dev_chunk3", "table1_chunk3", "table1_chunk2_15_10"))
    c2, c3 = row(dev2, "los_c2", 20, "chunk 2"), row(dev3, "los_c3", 20, "chunk 3")
    if not identical(c2, row(dev3, "los_c2", 20)):
        raise ValueError("dev_chunk2 and dev_chunk3 (one call) differ on chunk 2's dev episodes")
    md = ["## 10. A third 12M-step chunk of PGF-MAPPO + line_of_sight (`gpu_chunk3.sh`)", "",
          f"train/ft20.sh's recipe with `FT_SEED=2` from chunk 2's policy (`checkpoints/chunk2/los/pgf_mappo`): "
          f"{t['env_steps']:,} steps, {t['wall_s']:.0f} s at {t['env_steps_per_s']:,.0f} env-steps/s, {t['device_kind']} "
          f"(`gpu/train_los_c3/`; its policy file did not come back to the repository). All rows of this section "
          f"ran in that one call ({device(dev3)}).", "",
          "| episodes | policy | SR (95% CI) | paired vs chunk 3 (both / that only / chunk 3 only) |", "|---|---|---|---|"]
    lines = [("dev 20x20", r) for r in (row(dev2, "los_s0", 20, "chunk 1"), c2, c3,
                                         row(dev2, "euclid_ft20", 20, "Euclidean chunk 1"),
                                         row(dev2, "euclid_c2", 20, "Euclidean chunk 2"))]
    lines += [("Table I 20x20", row(t3, m, 20, n)) for m, n in (("los_c2", "chunk 2"), ("los_c3", "chunk 3"),
                                                                 ("euclid_c2", "Euclidean chunk 2"))]
    for size in (15, 10):
        lines += [(f"Table I {size}x{size}", row(t15, m, size, n)) for m, n in (
            ("los_s0", "chunk 1"), ("los_c2", "chunk 2"), ("los_c3", "chunk 3"),
            ("euclid_ft20", "Euclidean chunk 1"), ("euclid_c2", "Euclidean chunk 2"))]
    ref = {eps: r for eps, r in lines if r[0] == "chunk 3"}
    for eps, r in lines:
        p = "-" if r[0] == "chunk 3" else pair(r, ref[eps])
        md.append(f"| {eps} ({r[4]['episodes']}) | {r[0]} | {fmt_sr(r[4])} | {p} |")
    det = ROOT / "results/screens/gpu_determinism/gpu/table1_level0"
    if det.exists():
        md += ["", "### Table I 20x20 in other processes", "",
               f"The same three policies and starts in this call (`table1_chunk3`, autotuning as shipped), in section 9's "
               f"call (`table1_chunk2`, the same) and without autotuning on another machine (`../gpu_determinism/gpu/"
               f"table1_level0`, {device(det)}, `--xla_gpu_autotune_level=0`, the evaluation's default since):", "",
               "| policy | `table1_chunk2` | `table1_chunk3` | `table1_level0` | episodes differing (outcome or steps), chunk2 / chunk3 vs level0 |",
               "|---|---|---|---|---|"]
        for m in ("los_c2", "euclid_c2", "los_s0"):
            a, c = row(GPU / "table1_chunk2", m, 20), row(det, m, 20)
            b = row(t3, m, 20) if (m, 20) in rows(t3) else None
            md.append(f"| {m} | {fmt_sr(a[4])} | {fmt_sr(b[4]) if b else '-'} | {fmt_sr(c[4])} | "
                      f"{differing(a, c)} / {differing(b, c) if b else '-'} |")
        md += ["", "../gpu_determinism/README.md has the six processes of that study (two machines)."]
    md += equal_budget(det)
    return md + [""]


def equal_budget(level0: Path) -> list[str]:
    """Chunk 2 of PGF-MAPPO + line_of_sight against chunk 2 of Euclidean (two 12M-step chunks each), paired on
    every set of starts where both ran, and pooled over the sets whose starts are disjoint: the GPU's dev
    episodes, each CPU dev starts seed, and the Table I 20x20 maps once (the GPU row without autotuning, the
    evaluation's default; the CPU's Table I row, other draws of the same maps, is shown beside it, not pooled)."""
    sets = [("dev 20x20, GPU (1000)", row(GPU / "dev_chunk2", "euclid_c2", 20), row(GPU / "dev_chunk2", "los_c2", 20), True)]
    for f in sorted(HERE.glob("chunk2_euclid_dev_cpu_s*")):  # los_c2 in the same run, or in chunk2_dev_cpu_sN/
        pgf = f if ("los_c2", 20) in rows(f) else HERE / f.name.replace("chunk2_euclid_", "chunk2_")
        seed = json.loads((f / "table1.json").read_text())["args"]["seed"]
        euc = row(f, "euclid_c2", 20)
        sets.append((f"dev 20x20, CPU, starts seed {seed} ({euc[4]['episodes']})", euc, row(pgf, "los_c2", 20), True))
    if level0.exists():
        sets.append(("Table I 20x20, GPU without autotuning (200)", row(level0, "euclid_c2", 20), row(level0, "los_c2", 20), True))
    sets.append(("Table I 20x20, CPU (200)", row(HERE / "chunk2_euclid_table1_20_cpu", "euclid_c2", 20),
                 row(HERE / "chunk2_table1_20_cpu", "los_c2", 20), False))
    md = ["", "### Two chunks each: PGF-MAPPO + line_of_sight against Euclidean", "",
          "| episodes | Euclidean chunk 2 | PGF-MAPPO chunk 2 | both / Euclidean only / PGF only, McNemar p | pooled |",
          "|---|---|---|---|---|"]
    cs = []
    for name, euc, pgf, pooled in sets:
        c = counts(euc, pgf)
        if pooled:
            cs.append(c)
        md.append(f"| {name} | {fmt_sr(euc[4])} | {fmt_sr(pgf[4])} | {fmt_pair(c)} | {'yes' if pooled else 'no'} |")
    t = pool(cs)
    md += ["", f"Pooled over the {len(cs)} disjoint sets ({t['episodes']} pairs): Euclidean only {t['only_reference']}, "
           f"PGF-MAPPO only {t['only_method']}, McNemar p = {t['mcnemar_p']:.2g} (sets taken as fixed; one training "
           "seed per method, so this is about these two policies, not the recipes; the pooling was chosen after "
           "the rows were seen)."]
    dev0 = ROOT / "results/screens/gpu_determinism/gpu/dev_level0"
    if dev0.exists():  # the same 1000 dev starts as the first set, without autotuning (../gpu_determinism/README.md)
        c2, c1 = (counts(row(dev0, e, 20), row(dev0, g, 20)) for e, g in (("euclid_c2", "los_c2"), ("euclid_ft20", "los_s0")))
        t0 = pool([c2] + cs[1:])
        md += ["", f"The first set's 1000 dev starts again without autotuning (`../gpu_determinism/gpu/dev_level0`, "
               f"{device(dev0)}): chunk 2 against chunk 2 {fmt_pair(c2)}; chunk 1 against chunk 1 {fmt_pair(c1)} "
               f"(both / Euclidean only / PGF only). With that draw in its place the pool is Euclidean only "
               f"{t0['only_reference']}, PGF-MAPPO only {t0['only_method']}, McNemar p = {t0['mcnemar_p']:.2g}."]
    return md


def main() -> None:
    g = lambda name: GPU / name  # noqa: E731
    md = ["# Line-of-sight guidance on the GPU: at evaluation, in short fine-tunes and in the committed fine-tune's recipe "
          "(with a CPU cross-check, section 7)",
          "", "Regenerated by `python results/screens/line_of_sight/summarize_gpu.py` from the folders named in each table. "
          "Dev rows: 1000 episodes of 20x20 dev layouts (`--layout-set dev`, seeds 0-49, never trained on), "
          "starts hash `bb07da34ea84671d`; Table I rows: the frozen evaluation maps.", ""]

    base = row(g("dev_eval"), "pgf_ft20", 20, "ft20 PGF-MAPPO (A*)")
    pid = row(g("dev_pid"), "pid", 20, "PID (A*)")
    pid_los = row(g("dev_pid_los"), "pid", 20, "PID, line_of_sight")
    md += table("1. At evaluation only (trained without it), 1000 dev 20x20 episodes", [
        base, row(g("dev_eval"), "pgf_ft20_los", 20, "ft20 PGF-MAPPO, line_of_sight"),
        row(g("dev_eval"), "euclidean_ft20", 20, "ft20 Euclidean (its straight line)"),
        row(g("dev_eval"), "euclid_astar", 20, "ft20 Euclidean's policy on A*"),
        row(g("dev_eval"), "euclid_astar_los", 20, "ft20 Euclidean's policy on A*, line_of_sight")], base)
    md += [f"PID without / with line_of_sight: {fmt_sr(pid[4])} / {fmt_sr(pid_los[4])}; "
           f"paired (both / without only / with only): {pair(pid, pid_los)}.",
           f"Euclidean's policy on A*, without / with: {pair(row(g('dev_eval'), 'euclid_astar', 20), row(g('dev_eval'), 'euclid_astar_los', 20))}.", ""]

    seeds = [("1", g("dev_ft"), "los", "cell", g("eval20")), ("2", g("dev_seeds"), "los2", "cell2", g("eval_seeds")),
             ("3", g("dev_seeds"), "los3", "cell3", g("eval_seeds"))]
    md += ["## 2. Fine-tuned a further 2,097,152 steps from ft20 PGF-MAPPO with line_of_sight, and the same budget without",
           "", "Both from `checkpoints/ft20/pgf_mappo`, on the 20x20 dev bank 1000-1063, training seed as given. "
           "Seed 1 ran in the H100 call (`gpu_los.sh`), seeds 2 and 3 in an H200 call (`gpu_los_seeds.sh`).", "",
           "| seed | dev 20x20: with | without | paired (both / with only / without only) | Table I 20x20: with | without | paired |",
           "|---|---|---|---|---|---|---|"]
    cs = []
    for s, dev, los, cell, t1 in seeds:
        a, b = row(dev, los, 20), row(dev, cell, 20)
        ta, tb = row(t1, los, 20), row(t1, cell, 20)
        c = counts(a, b)
        md.append(f"| {s} | {fmt_sr(a[4])} | {fmt_sr(b[4])} | {fmt_pair(c)} | {fmt_sr(ta[4])} ({device(t1)}) | {fmt_sr(tb[4])} | {pair(ta, tb)} |")
        cs.append(c)
    tot = pool(cs)
    md += ["", f"Pooled over the three seeds' dev episodes ({tot['episodes']} pairs): with only {tot['only_reference']}, "
           f"without only {tot['only_method']}, McNemar p = {tot['mcnemar_p']:.2g} (seeds treated as fixed).", ""]

    full = row(g("dev_full"), "los_full", 20, "ft20 recipe + line_of_sight")
    base3 = row(g("dev_full"), "pgf_ft20", 20, "ft20 PGF-MAPPO (committed)")
    if not identical(base3, base):
        raise ValueError("ft20 PGF-MAPPO's dev episodes differ between the H100 and H200 calls")
    md += table("3. The committed fine-tune's recipe with line_of_sight (train/ft20.sh's command + line_of_sight=true), dev",
                [base3, full, row(POINT / "dev20_ft20", "euclidean_ft20", 20, "ft20 Euclidean")], base3,
                "Trained in `gpu_los_full.sh`: from `checkpoints/pgf_mappo`, seed 0, 12,582,912 steps, 193 s at "
                "87,991 env-steps/s on the H200 (`gpu/train_los_full/`). ft20 PGF-MAPPO's 1000 dev episodes are "
                "identical episode for episode in the H100 call (`gpu/dev_eval`) and this H200 call.")
    md += [f"ft20 recipe + line_of_sight vs ft20 Euclidean (dev): "
           f"{pair(row(POINT / 'dev20_ft20', 'euclidean_ft20', 20), full)} (both / Euclidean only / this only).", ""]
    for n, size, other in ((4, 20, POINT / "ev20_b"), (5, 15, POINT / "ev15")):
        t = row(g("eval_full"), "los_full", size, "ft20 recipe + line_of_sight")
        tb = row(g("eval_full"), "pgf_ft20", size, "ft20 PGF-MAPPO")
        lines = [tb, t, row(other, "euclidean_ft20", size, "ft20 Euclidean")]
        for m, mo in (("pgf_mappo_ft20", "pgf_mappo_ft20"), ("euclidean_ft20", "euclidean_ft20")):
            if not identical(row(ROOT / "results/eval_ft20", m, size), row(other, mo, size)):
                raise ValueError(f"{m} {size}x{size}: results/eval_ft20 (H100) and {other.name} (H200) differ")
        for m, name in (("vanilla_ft20", "ft20 Vanilla MAPPO"), ("no_suppression", "w/o Angle Suppression"),
                        ("mappo_rnd", "ft20 MAPPO + RND")):
            lines.append(row(ROOT / "results/eval_ft20", m, size, name))
        md += table(f"{n}. Table I {size}x{size} (200 episodes), beside the committed rows", lines, t,
                    "Paired against the line-of-sight fine-tune. `results/eval_ft20` ran on an H100; its ft20 "
                    "PGF-MAPPO and Euclidean episodes are identical to the H200 rows of `point_scratch` on both sizes.")
    md += ["## 6. The same policy and starts on two machines", ""]
    for m in ("pgf_ft20", "euclidean_ft20"):
        a = row(g("eval20"), m, 20)
        b = row(ROOT / "results/eval_ft20", {"pgf_ft20": "pgf_mappo_ft20"}.get(m, m), 20)
        if a[4]["starts"] != b[4]["starts"]:
            raise ValueError(f"{m}: eval20 and results/eval_ft20 ran on different starts")
        md.append(f"- {m}, Table I 20x20: {fmt_sr(a[4])} in `gpu/eval20` ({device(a[1])}, this session) and "
                  f"{fmt_sr(b[4])} in `results/eval_ft20` ({device(b[1])}, an earlier machine); {differing(a, b)} of "
                  f"{a[4]['episodes']} episodes differ in outcome or steps.")
    md += ["- The same code on the 2-core CPU (`ft20_table1_20_cpu/`, at 556e979, and again at 147f8a3, before the "
           "line-of-sight commit) gave the same 200 outcomes and steps at both commits, so the change did not move them; "
           "the dev rows of the two cards (section 3) are identical. What differs between the two H100 "
           "runs was not isolated (no device time was left); compare rows of one call, or of calls shown to agree.", ""]
    md += ["## 7. Cross-check on the 2-core CPU: the committed ft20 PGF-MAPPO and its line-of-sight fine-tune", "",
           "CPU rollouts round differently from the GPU's, so their episodes are other draws of the same starts' "
           "dynamics; seeds 11-14 are other dev starts than the GPU rows'.", "",
           "| run | ft20 PGF-MAPPO | ft20 recipe + line_of_sight | both / ft20 only / line_of_sight only, McNemar p |",
           "|---|---|---|---|"]
    anat = HERE / "anatomy_cpu"
    a = [e["outcome"] == "captured" for e in json.loads((anat / "pgf_mappo_ft20_20_dev_s11_e200.json").read_text())["episodes"]]
    b = [e["outcome"] == "captured" for e in json.loads((anat / "pgf_mappo_ft20_los_20_dev_s11_e200.json").read_text())["episodes"]]
    runs = [("`anatomy_cpu/` (seed 11, 200 episodes)", a, b)]
    for f in sorted(HERE.glob("ft20_los_dev_cpu_s*")):
        r = rows(f)
        if r[("pgf_ft20", 20)]["starts"] != r[("pgf_ft20_los", 20)]["starts"]:
            raise ValueError(f"{f.name}: the two rows ran on different starts")
        args = json.loads((f / "table1.json").read_text())["args"]
        runs.append((f"`{f.name}/` (seed {args['seed']}, {args['episodes']} episodes, "
                     f"`python -m pgf_mjx.evaluate {' '.join('--policy ' + x for x in args['policy'])} ...`)",
                     captures(f, "pgf_ft20", 20), captures(f, "pgf_ft20_los", 20)))
    cs = []
    for name, a, b in runs:
        c = pair_counts(a, b)
        cs.append(c)
        md.append(f"| {name} | {100 * sum(a) / len(a):.1f}% | {100 * sum(b) / len(b):.1f}% | {fmt_pair(c)} |")
    c = pool(cs)
    n = c["episodes"]
    md += [f"| pooled dev ({n} episodes) | {100 * (c['both'] + c['only_reference']) / n:.1f}% | "
           f"{100 * (c['both'] + c['only_method']) / n:.1f}% | - / {c['only_reference']} / {c['only_method']}, "
           f"p = {c['mcnemar_p']:.2g} |"]
    tf = [json.loads((HERE / "tf32_dev_cpu_s12" / m / "nudge.json").read_text())["rows"][0] for m in ("pgf_ft20", "pgf_ft20_los")]
    if tf[0]["starts"] != tf[1]["starts"]:
        raise ValueError("tf32_dev_cpu_s12: the two runs ran on different starts")
    md.append(f"| dev, seed 12, 400 episodes, TF32-rounded products (`tf32_dev_cpu_s12/`, `python -m pgf_mjx.sensitivity "
              f"--method pgf_mappo --checkpoints checkpoints/ft20[/los] --size 20 --episodes 400 --layout-set dev --seed 12 --tf32`) | "
              f"{100 * tf[0]['sr']:.1f}% | {100 * tf[1]['sr']:.1f}% | {fmt_pair(pair_counts(tf[0]['captured'], tf[1]['captured']))} |")
    a = row(HERE / "ft20_table1_20_cpu", "pgf_ft20", 20)
    b = row(HERE / "ft20_los_table1_20_cpu", "pgf_ft20_los", 20)
    md += [f"| Table I 20x20, 200 episodes (`ft20_table1_20_cpu/`, `ft20_los_table1_20_cpu/`) | {fmt_sr(a[4])} | {fmt_sr(b[4])} | "
           f"{pair(a, b)} |", ""]
    md += recipe_seeds(base3, full, seeds)
    if (GPU / "table1_chunk2").exists():
        md += chunks()
    if (GPU / "train_los_c3").exists():
        md += third_chunk()
    (GPU / "summary.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
