"""The Table I evaluator: every committed checkpoint, the runtime-data policy step, and one short
evaluation (identical keys give identical results; every method runs from the same starts)."""

from pathlib import Path

import jax
import numpy as np
import pytest

from pgf_mjx.learn import checkpoint
from pgf_mjx.eval import evaluate

ROOT = Path(__file__).resolve().parents[1]
# Table I's policies (checkpoints/METHOD) and the 20x20 fine-tunes (checkpoints/chunk2/, PGF-MAPPO's with the
# line-of-sight shortcut in checkpoints/chunk2/los/)
COMMITTED = sorted(p.parent.relative_to(ROOT / "checkpoints").as_posix() for p in (ROOT / "checkpoints").rglob("policy.json"))


def test_every_learned_method_has_a_committed_checkpoint():
    for name, m in evaluate.METHODS.items():
        if m.checkpoint is not None:
            assert m.checkpoint in COMMITTED, f"{name}: no checkpoints/{m.checkpoint}"


@pytest.mark.parametrize("name", COMMITTED)
def test_committed_checkpoint_loads_and_its_step_normalises_as_trained(name):
    """Each committed policy loads, trained on the switches its method says, and its step (the one
    policy application: `apply_policy` over `Policy.weights`, as the evaluator jits it) equals the
    network on the observations normalised and clipped by hand."""
    policy = checkpoint.load_policy(ROOT / "checkpoints" / name)
    assert policy.mean.shape == (53,)
    base = name.rsplit("/", 1)[-1]  # chunk2/euclidean: the euclidean method, fine-tuned
    methods = [m for m, spec in evaluate.METHODS.items() if spec.checkpoint == base and not spec.switches]
    assert methods, f"checkpoints/{name}: no method of evaluate.METHODS uses a policy named {base}"
    from pgf_mjx.learn import mappo
    from pgf_mjx.methods import TRAINED

    for m in methods:  # the policy's training switches are the method's (pgf_mjx.methods.METHODS), but for
        # the map switches a fine-tune may set (chunk2/los: line_of_sight), which the policy file then records
        layer = mappo.make_training("table1", method=m)[0].cfg if m in TRAINED else None
        want = {k: getattr(layer, k) for k in mappo.PGF_SWITCHES} if layer is not None else None
        if want is not None:
            if "los" in name.split("/")[:-1]:  # chunk2/los/
                want = {**want, "line_of_sight": True}
            assert policy.pgf_switches == want, (m, policy.pgf_switches)
    obs = 3.0 * jax.random.normal(jax.random.PRNGKey(1), (6, 53))
    h0 = 0.1 * jax.random.normal(jax.random.PRNGKey(2), (6, policy.nets.hidden_size))
    x = (obs - policy.mean) / policy.std if policy.normalize else obs
    x = x if policy.obs_clip is None else np.clip(x, -policy.obs_clip, policy.obs_clip)
    h_ref, logits, _ = policy.nets.apply(policy.params, h0, x)
    a_ref = policy.nets.dist.mode(logits) * np.asarray(policy.action_scale)
    h, a = jax.jit(lambda w, h, o: checkpoint.apply_policy(policy.nets, w, h, o))(policy.weights(), h0, obs)
    np.testing.assert_allclose(np.asarray(h), np.asarray(h_ref), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(a), np.asarray(a_ref), rtol=1e-5, atol=1e-6)
    assert np.all(np.abs(np.asarray(a)) <= np.array([0.6, 0.4]) + 1e-6)


def test_dense_fine_tunes_trained_away_from_the_dev_and_evaluation_layouts():
    """A committed policy trained on dense layouts used dev seeds that neither `evaluate
    --layout-set dev` (seeds 0..49, which chose it) nor Table I (EVAL_SEED_OFFSET + i) uses."""
    import json

    from pgf_mjx.sim import layout

    dense = 0
    for name in COMMITTED:
        env = json.loads((ROOT / "checkpoints" / name / "policy.json").read_text())["env_config"]
        if env["arena_size"] == 10:
            continue
        dense += 1
        assert env["layout_set"] == "dev", name
        first, n = env["layout_seed"], env["n_layouts"]
        assert 50 <= first and first + n <= layout.EVAL_SEED_OFFSET, (name, first, n)
    assert dense == sum(name.startswith("chunk2/") for name in COMMITTED) > 0


def test_unknown_method_is_an_error_listing_the_methods():
    with pytest.raises(ValueError, match="methods: all, pid"):
        evaluate.resolve(["pgf"])
    assert evaluate.resolve(["all", "pid"]) == list(evaluate.METHODS)


def test_evaluation_is_deterministic_and_shares_starts():
    """PGF-MAPPO and the same checkpoint as an extra row: one compiled rollout, the same starts and
    keys, so identical outcomes; a second evaluation with the same seed repeats them exactly."""
    kw = dict(sizes=[10], episodes=3, layouts=4, steps=24, seed=3, layer="current",
              policies={"again": str(ROOT / "checkpoints" / "pgf_mappo")})
    rows, records = evaluate.evaluate(["pgf_mappo", "again"], **kw)
    assert [r["method"] for r in rows] == ["pgf_mappo", "again"]
    assert rows[0]["starts"] == rows[1]["starts"]
    assert rows[1]["compile_s"] == 0.0  # the second policy reused the compiled rollout
    a = [(r["captured"], r["steps"], r["collisions"]) for r in records if r["method"] == "pgf_mappo"]
    b = [(r["captured"], r["steps"], r["collisions"]) for r in records if r["method"] == "again"]
    assert a == b and len(a) == 3
    assert rows[0]["episodes_digest"] == rows[1]["episodes_digest"] == evaluate.episodes_digest(
        [c for c, _, _ in a], [s for _, s, _ in a])
    assert all(0 < s <= 24 for _, s, _ in a)  # the episodes ran (frozen once done)
    rows2, records2 = evaluate.evaluate(["pgf_mappo"], **kw)
    assert [r for r in records2] == [r for r in records if r["method"] == "pgf_mappo"]
    assert rows2[0]["starts"] == rows[0]["starts"]
    other = evaluate.Evaluator(10, 3, 4, 24, seed=4)
    assert evaluate.starts_digest(other.lay, other.pose, other.keys) != rows[0]["starts"]


def test_episodes_digest_changes_with_any_outcome_or_length():
    cap, steps = [True, False, True], [40, 512, 77]
    d = evaluate.episodes_digest(cap, steps)
    assert evaluate.episodes_digest(np.array(cap), np.array(steps, np.int32)) == d  # dtypes do not matter
    assert evaluate.episodes_digest([True, True, True], steps) != d
    assert evaluate.episodes_digest(cap, [40, 512, 78]) != d
    assert evaluate.episodes_digest(cap[::-1], steps[::-1]) != d  # episode order does
    with pytest.raises(ValueError, match="one value per episode"):
        evaluate.episodes_digest(cap, steps[:2])


def test_switches_are_set_over_a_methods_own(monkeypatch):
    """`switches` reach the rollout over the method's own (the policy's, then "w/o Angle
    Suppression"'s); other methods keep theirs. The rollout is replaced: nothing compiles."""
    seen = []

    def run(self, switches, policy=None):
        seen.append(dict(switches))
        n = self.episodes
        return {"captured": np.zeros(n, bool), "steps": np.full(n, self.steps), "collisions": np.zeros(n, int),
                "layout": np.asarray(self.lay), "starts": self.starts, "compile_s": 0.0, "run_s": 1.0}

    monkeypatch.setattr(evaluate.Evaluator, "run", run)
    own = checkpoint.load_policy(ROOT / "checkpoints" / "pgf_mappo").pgf_switches
    assert own["guidance"] == "astar" and own.get("suppression", True)
    rows, _ = evaluate.evaluate(["pid", "pgf_mappo", "no_suppression", "swapped"], sizes=[10], episodes=2, layouts=1,
                                steps=8, policies={"swapped": str(ROOT / "checkpoints" / "pgf_mappo")},
                                switches={"swapped": {"guidance": "euclidean"}, "no_suppression": {"w_angle": 1.0}},
                                layer="current")
    assert [r["method"] for r in rows] == ["pid", "pgf_mappo", "no_suppression", "swapped"]
    assert seen == [{}, own, {**own, "suppression": False, "w_angle": 1.0}, {**own, "guidance": "euclidean"}]
    assert [r["switches"] for r in rows] == seen  # the rows say which switches ran
    with pytest.raises(ValueError, match="not among the methods"):
        evaluate.evaluate(["pid"], sizes=[10], episodes=2, switches={"pgf_mappo": {"guidance": "euclidean"}})


@pytest.mark.parametrize("argv, says", [
    (["--switch", "pgf_mappo", "--out", "x"], "NAME:KEY=VALUE"),
    (["--switch", "pgf_mappo:guidance", "--out", "x"], "NAME:KEY=VALUE"),
    (["--switch", "pgf_mappo:no_such_key=1", "--out", "x"], "--switch pgf_mappo: "),
    (["--switch", "pgf_mappo:guidance=euclidean"], "give --out"),
    (["--methods", "pid", "--switch", "pgf_mappo:guidance=euclidean", "--out", "x"], "not among the methods pid"),
    # a switch valid alone, invalid over the policy's own (line_of_sight needs A* guidance): refused before any run
    (["--methods", "los", "--policy", f"los={ROOT / 'checkpoints/chunk2/los/pgf_mappo'}", "--layer", "current",
      "--switch", "los:guidance=euclidean", "--out", "x"], "los runs the switches"),
    # a policy of an earlier guidance layer runs on today's only when asked
    (["--methods", "pgf_mappo", "--out", "x"], "trained on an earlier guidance layer (layer: earlier in policy.json); "
                                               "pass --layer current"),
    (["--methods", "x", "--policy", "x=no/such/policy", "--out", "x"], "no policy in no/such/policy"),
])
def test_bad_switch_is_a_clear_error(argv, says, monkeypatch, capsys):
    monkeypatch.setattr(evaluate, "evaluate", lambda *a, **k: pytest.fail("evaluated despite a bad --switch"))
    with pytest.raises(SystemExit):
        evaluate.main(argv)
    assert says in capsys.readouterr().err


def test_dev_layout_set_gives_other_dense_layouts_than_evaluation(tmp_path, monkeypatch, capsys):
    """`--layout-set dev` (choosing between policies) draws the dense layouts from the training
    seeds: other spawns, and a rollout env (its own compile-cache entry) on other obstacles, with
    the same headings and keys; its tables never merge into Table I."""
    import json

    ev, dev = (evaluate.Evaluator(15, 4, 2, 24, seed=0, layout_set=s) for s in ("eval", "dev"))
    assert evaluate.starts_digest(ev.lay, ev.pose, ev.keys) != evaluate.starts_digest(dev.lay, dev.pose, dev.keys)
    np.testing.assert_array_equal(np.asarray(ev.pose[..., 2]), np.asarray(dev.pose[..., 2]))
    assert not np.allclose(np.asarray(ev.pose[..., :2]), np.asarray(dev.pose[..., :2]))
    pe_ev, pe_dev = ev._fn({}, None)[0], dev._fn({}, None)[0]
    assert pe_ev is not pe_dev and (pe_ev.env.cfg.layout_set, pe_dev.env.cfg.layout_set) == ("eval", "dev")
    assert not np.array_equal(np.asarray(pe_ev._free), np.asarray(pe_dev._free))  # other obstacles
    with pytest.raises(SystemExit):
        evaluate.main(["--layout-set", "train"])

    def ran(*a, **k):
        raise AssertionError("evaluated: --checkpoints without --out must be refused first")

    monkeypatch.setattr(evaluate, "evaluate", ran)
    for argv in (["--checkpoints", "checkpoints/chunk2/los"], ["--policy", "pgf_mappo=checkpoints/chunk2/los/pgf_mappo"]):
        with pytest.raises(SystemExit):  # other policies never land in results/eval by default
            evaluate.main(argv + ["--methods", "pid"])
        assert "give --out" in capsys.readouterr().err
    (tmp_path / "table1.json").write_text(json.dumps({"device": "cpu", "args": {"layout_set": "dev"}, "rows": []}))
    with pytest.raises(ValueError, match="only evaluation-layout runs merge"):
        evaluate.merge([str(tmp_path)], tmp_path / "out")


def test_boulders_family_runs_on_its_own_layouts_and_never_lands_in_table_one(tmp_path, monkeypatch, capsys):
    """`--family boulders`: the same seeds and headings on other (fewer, larger) obstacles, in an env
    of its own; no 10 m layouts; its tables go to results/eval_boulders, say so, and never merge."""
    import json

    from pgf_mjx.eval import rule_eval

    dense, boulders = (evaluate.Evaluator(15, 4, 2, 24, seed=0, family=f) for f in ("dense", "boulders"))
    assert dense.starts != boulders.starts
    np.testing.assert_array_equal(np.asarray(dense.pose[..., 2]), np.asarray(boulders.pose[..., 2]))
    bank = boulders._fn({}, None)[0].env.bank
    assert boulders._fn({}, None)[0] is not dense._fn({}, None)[0]
    assert bank.n_obstacles.tolist() == [8, 8] and bank.radii[:, :8].min() >= 1.0
    with pytest.raises(ValueError, match="drop 10 from --sizes"):
        evaluate.evaluate(["pid"], sizes=[15, 10], episodes=2, family="boulders")

    calls = []

    def ran(methods, sizes, episodes, layouts, steps, seed, checkpoints, policies, on_row, layout_set, switches, family,
            layer, setups):
        calls.append(family)
        on_row({"method": "pid", "label": "PID (Rule)", "size": 15, **rule_eval.summarise([True, False], [10, 512], [0, 1]),
                "paper_sr": None, "paper_steps": None, "starts": "s", "episodes_digest": "d", "compile_s": 1.0, "run_s": 2.0,
                "env_steps_per_s": 100.0}, [])
        return [], []

    monkeypatch.setattr(evaluate, "evaluate", ran)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit):
        evaluate.main(["--methods", "pid", "--family", "boulders"])  # default sizes hold 10
    assert "drop 10 from --sizes" in capsys.readouterr().err and not calls
    for argv, says in ((["--checkpoints", "checkpoints/chunk2/los"], "results/eval_boulders, holds Table I's policies"),
                       (["--merge", "a", "b"], "drop --family boulders")):
        with pytest.raises(SystemExit):  # the committed boulders table is never overwritten by other policies
            evaluate.main(argv + ["--methods", "pid", "--sizes", "15", "--family", "boulders"])
        assert says in capsys.readouterr().err and not calls
    evaluate.main(["--methods", "pid", "--sizes", "15", "--family", "boulders", "--episodes", "2"])
    out = tmp_path / "results" / "eval_boulders"
    assert calls == ["boulders"] and json.loads((out / "table1.json").read_text())["args"]["family"] == "boulders"
    assert "BOULDERS (boulders family, not Table I) evaluation layouts" in (out / "table1.md").read_text()
    with pytest.raises(ValueError, match="only dense-family runs merge"):
        evaluate.merge([str(out)], tmp_path / "merged")


def test_merge_orders_rows_keeps_sources_and_refuses_duplicates(tmp_path):
    import json

    from pgf_mjx.eval import rule_eval

    def row(method, size, k):
        return {"method": method, "label": method, "size": size, **rule_eval.summarise([True] * k + [False] * (4 - k),
                [10] * 4, [0] * 4), "paper_sr": None, "paper_steps": None, "compile_s": 1.0, "run_s": 2.0,
                "env_steps_per_s": 100.0}

    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    (a / "table1.json").write_text(json.dumps({"device": "cpu:cpu", "rows": [row("pgf_mappo", 15, 3), row("euclidean", 10, 4)]}))
    (b / "table1.json").write_text(json.dumps({"device": "gpu:H100", "rows": [row("vanilla_mappo", 10, 1)]}))
    pid = tmp_path / "pid_table.json"
    pid.write_text(json.dumps({"device": "gpu:H100", "rows": [{**row("PID (Rule)", 10, 2), "rollout_s": 5.0}]}))
    rows = evaluate.merge([str(a), str(b), str(pid)], tmp_path / "out")
    assert [(r["method"], r["size"]) for r in rows] == [("pid", 10), ("vanilla_mappo", 10), ("euclidean", 10), ("pgf_mappo", 15)]
    assert [r["sr"] for r in rows] == [0.5, 0.25, 1.0, 0.75]
    assert rows[0]["device"] == "gpu:H100" and rows[2]["device"] == "cpu:cpu"
    md = (tmp_path / "out" / "table1.md").read_text()
    assert md.index("PID (Rule)") < md.index("vanilla_mappo") < md.index("euclidean")
    with pytest.raises(ValueError, match="more than one source"):
        evaluate.merge([str(a), str(a)], tmp_path / "out2")


@pytest.mark.parametrize("only_a,only_b", [(0, 0), (0, 1), (5, 0), (3, 7), (12, 12), (49, 46), (77, 26), (1, 40)])
def test_mcnemar_p_equals_scipy_binomial_test(only_a, only_b):
    from scipy import stats

    n = only_a + only_b
    want = 1.0 if n == 0 else stats.binomtest(only_a, n, 0.5).pvalue
    assert evaluate.mcnemar_p(only_a, only_b) == pytest.approx(want, rel=1e-9)
    assert evaluate.mcnemar_p(only_b, only_a) == pytest.approx(want, rel=1e-9)
    with pytest.raises(ValueError, match=">= 0"):
        evaluate.mcnemar_p(-1, 3)


def test_paired_counts_hand_made_episodes_and_skips_unmatched_starts(tmp_path, capsys):
    import csv
    import json

    outcomes = {  # method -> captured per episode of one size
        "pgf_mappo": [True, True, True, True, False, False],
        "euclidean": [True, False, False, False, False, False],
        "vanilla_mappo": [False] * 6,  # other starts: never paired
        "pid": [True] * 6,  # no starts hash (a rule_eval row): never paired
    }
    starts = {"pgf_mappo": "s", "euclidean": "s", "vanilla_mappo": "other", "pid": None}
    rows = [{"method": m, "size": 20, "starts": starts[m]} for m in outcomes] + [{"method": "euclidean", "size": 15, "starts": "t"}]
    records = [{"method": m, "size": "20", "episode": str(i), "captured": str(c)} for m, cs in outcomes.items() for i, c in enumerate(cs)]
    records += [{"method": "euclidean", "size": "15", "episode": "0", "captured": "True"}]  # no reference row on 15x15
    (tmp_path / "table1.json").write_text(json.dumps({"rows": rows, "device": "gpu:Some Card"}))
    with open(tmp_path / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, ["method", "size", "episode", "captured"])
        w.writeheader()
        w.writerows(records[::-1])  # any order: pairs and read_run go by episode index
    evaluate.main(["--paired", str(tmp_path)])
    out = capsys.readouterr().out
    assert "| 20x20 | pgf_mappo | euclidean | 1 | 3 | 0 | 2 | 0.25 |" in out
    assert "pid on 20x20 (no starts hash)" in out and "vanilla_mappo on 20x20 (other starts)" in out
    pairs = json.loads((tmp_path / "paired.json").read_text())
    assert [p for p in pairs if "skipped" not in p] == [
        {"size": 20, "reference": "pgf_mappo", "method": "euclidean", "episodes": 6, "both": 1, "only_reference": 3,
         "only_method": 0, "neither": 2, "mcnemar_p": 0.25}]
    assert sorted(p["method"] for p in pairs if "skipped" in p) == ["pid", "vanilla_mappo"]
    # in-memory records (bools, numpy bools) pair the same as the CSV's strings
    live = [{**r, "captured": np.bool_(r["captured"] == "True") if i % 2 else r["captured"] == "True"}
            for i, r in enumerate(records)]
    assert evaluate.paired(rows, live, "pgf_mappo") == pairs
    # bad input: unknown reference, other episode sets, unreadable outcomes, no reference records, no folder
    with pytest.raises(SystemExit):
        evaluate.main(["--paired", str(tmp_path), "--reference", "nope"])
    assert "no method 'nope'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="different episode sets"):
        evaluate.paired(rows, [r for r in records if (r["method"], r["episode"]) != ("euclidean", "5")], "pgf_mappo")
    with pytest.raises(ValueError, match="captured must be"):
        evaluate.paired(rows, [{**records[0], "captured": "1"}], "pgf_mappo")
    with pytest.raises(ValueError, match="recorded twice"):
        evaluate.paired(rows, records + records[:1], "pgf_mappo")
    with pytest.raises(ValueError, match="no per-episode records"):
        evaluate.paired(rows, [r for r in records if r["method"] != "pgf_mappo"], "pgf_mappo")
    with pytest.raises(SystemExit):
        evaluate.main(["--paired", str(tmp_path / "missing")])
    assert "table1.json not found" in capsys.readouterr().err
    # read_run: one method's row and its captures in episode order, what screens pair across folders
    row, captures = evaluate.read_run(tmp_path, "pgf_mappo")
    assert captures == outcomes["pgf_mappo"] and row["starts"] == "s" and row["device"] == "Some Card"
    with pytest.raises(ValueError, match="expected one row of 'euclidean'"):
        evaluate.read_run(tmp_path, "euclidean")  # rows on two sizes
    ref, row, counts = evaluate.pair_runs((tmp_path, "pgf_mappo"), (tmp_path, "pgf_mappo"))
    assert (counts["both"], counts["only_reference"], counts["only_method"]) == (4, 0, 0) and ref == row
    assert evaluate.pair_text(next(p for p in pairs if "skipped" not in p)) == "1 / 3 / 0, p = 0.25"
    with pytest.raises(ValueError, match="ran other starts"):
        evaluate.pair_runs((tmp_path, "pgf_mappo"), (tmp_path, "vanilla_mappo"))
