"""figures/vs_paper.md and its tables: rounding, claims statistics, policy flags, rewrite-only-on-change,
repeatability, and the README's code block."""
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vs_paper import claims, outputs, paper, policies, provenance, report, tables
from vs_paper.stats import wilson

ROOT = Path(__file__).resolve().parent.parent


# ---- tables ----------------------------------------------------------------------------------------
def _raw(errors: dict, speeds=paper.SPEEDS, seeds=(0,)):
    # speeds as the env returns them: float32 widened to float64 (0.8 -> 0.800000011920929)
    return pd.DataFrame([{"mode": m, "seed": s, "speed_mps": float(np.float32(v)), "tracking_error": e,
                          "cot": e * 10, "n_runs": 8} for m, e in errors.items() for s in seeds for v in speeds])


def test_float32_speeds_are_rounded_where_tables_are_made_and_read(tmp_path):
    tr = tables.speed_table(_raw({"PLS": 0.05}), "tracking_error", paper.TRACKING_ERROR)
    assert list(tr["speed_mps"]) == [0.5, 0.8, 1.0]  # exact, so reindex/isin on paper.SPEEDS finds them
    assert tr["paper"].tolist() == list(paper.TRACKING_ERROR["PLS"])
    tables.write_table(_raw({"PLS": 0.05}), "tracking_raw", "test", tmp_path)
    assert tables.read_table("tracking_raw", tmp_path)["speed_mps"].tolist() == [0.5, 0.8, 1.0]


def _push_df(rates: dict, n=2000, with_paper=True):
    rows = []
    for m, r in rates.items():
        for b, frac in zip(paper.FORCE_BINS, r):
            nb = int(n * b / 300)
            k = int(round(frac * nb))
            lo, hi = wilson(k, nb)
            rows.append({"mode": m, "force_bin": f"<{b}", "paper": paper.PUSH_SUCCESS[m][paper.FORCE_BINS.index(b)],
                         "ours": 100 * k / nb, "ours_sd_over_seeds": math.nan, "n_seeds": 1, "n_trials": nb,
                         "n_success": k, "ci_low": 100 * lo, "ci_high": 100 * hi})
    return pd.DataFrame(rows)


def test_dr_off_push_section_has_no_paper_number(tmp_path):
    df = _push_df({"PLS": (1.0, 0.9, 0.8, 0.7, 0.6)})
    tables.write_table(df, "push_success", "narrow", tmp_path)
    tables.write_table(df, "push_success_nodr", "off", tmp_path)
    text = report.write_vs_paper(tmp_path / "vs_paper.md", tmp_path, tmp_path / "no_policies")
    dr, nodr = text.split("## Push recovery success [%], narrow DR")[1].split("## Push recovery success [%], all")
    nodr = nodr.split("\n## ")[0]
    rows_dr = [ln for ln in dr.splitlines() if ln.startswith("| PLS |")]
    rows_off = [ln for ln in nodr.splitlines() if ln.startswith("| PLS |")]
    assert len(rows_dr) == len(rows_off) == 5
    assert "| 97.66 |" in rows_dr[2] and "-" in rows_dr[2].split("|")[-2]  # paper and Δ in the DR table
    for ln in rows_off:
        cells = [c.strip() for c in ln.split("|")[1:-1]]
        assert cells[2] == "—" and cells[-1] == "—", ln  # paper column and Δ are empty: no paper number


def test_report_rounds_to_stable_digits(tmp_path):
    tr = tables.speed_table(_raw({"PLS": 0.0598123}), "tracking_error", paper.TRACKING_ERROR)
    tables.write_table(tr, "tracking", "t", tmp_path)
    tables.write_table(_push_df({"PLS": (1.0, 0.9, 0.8, 0.7, 0.61234)}), "push_success", "p", tmp_path)
    text = report.write_vs_paper(tmp_path / "vs_paper.md", tmp_path, tmp_path / "none")
    assert "| PLS | 0.8 | 0.01448 | 0.0598 (1 seed: no CI) |" in text  # 3 significant digits for errors
    assert re.search(r"\| PLS \| <300 \| 85.65 \| 61\.2 \[\d+\.\d, \d+\.\d\]", text)  # 1 decimal for %
    assert "4th significant digit" in text and "11 of 2,000" in text


VIC_GOOD = {"PJS": (1, .99, .97, .93, .88), "PLS": (1, .99, .97, .93, .88), "IJS": (1, .99, .99, .98, .97),
            "HJLS": (1, .99, .97, .93, .88), "P20": (1, .95, .85, .75, .65), "P50": (1, .95, .85, .75, .65)}


@pytest.mark.parametrize("rates, verdict", [
    (VIC_GOOD, "PASS"),
    ({**VIC_GOOD, "PJS": (1, .95, .85, .75, .65)}, "inconclusive"),  # PJS = P20: the intervals straddle 0
    ({**VIC_GOOD, "PJS": (1, .9, .7, .5, .4)}, "FAIL"),  # PJS clearly worse than P20
])
def test_push_claim_verdicts(tmp_path, rates, verdict):
    tables.write_table(_push_df(rates), "push_success", "p", tmp_path)
    r = claims.evaluate_claims(tmp_path)["vic_beats_p20_push"]
    assert r.verdict == verdict, r
    assert "Newcombe" in r.test and "P20" in r.modes and r.n
    if verdict == "FAIL":
        assert "PJS − P20" in r.weakest


def test_single_trial_cannot_pass_and_missing_modes_are_named(tmp_path):
    # the old report printed PASS for the payload claim from one mode and one rollout
    pay = pd.DataFrame([{"mode": "PLS", "group": g, "kp_0kg": 20.2, "kp_5kg": 23.5, "fell_0kg": False,
                         "fell_5kg": False} for g in ("hip", "thigh", "calf")])
    tables.write_table(pay, "payload_stiffness", "p", tmp_path)
    r = claims.evaluate_claims(tmp_path)["payload_raises_stiffness"]
    assert r.verdict == "n/a (modes PJS, IJS, HJLS not trained)" and r.ok is None
    assert "+3.3" in r.weakest
    four = pd.concat([pay.assign(mode=m, kp_5kg=pay["kp_5kg"] + i) for i, m in enumerate(paper.VARIABLE_MODES)])
    tables.write_table(four, "payload_stiffness", "p", tmp_path)
    assert claims.evaluate_claims(tmp_path)["payload_raises_stiffness"].verdict == "PASS"
    tables.write_table(four.assign(kp_5kg=four["kp_0kg"] + np.repeat([3.0, -3.0, 1.0, -1.5], 3)),
                       "payload_stiffness", "p", tmp_path)
    assert claims.evaluate_claims(tmp_path)["payload_raises_stiffness"].verdict == "inconclusive"


def test_tracking_claim_per_heading_and_per_seed(tmp_path):
    # one seed per mode and no per-heading values: no interval, so no verdict either way
    raw = _raw({"PLS": 0.01, "PJS": 0.02, "IJS": 0.03, "HJLS": 0.04})
    tables.write_table(tables.speed_table(raw, "tracking_error", paper.TRACKING_ERROR), "tracking", "t", tmp_path)
    r = claims.evaluate_claims(tmp_path)["pls_tracks_best"]
    assert r.verdict == "inconclusive" and "Welch" in r.test
    # per-heading values: PLS better at every heading -> PASS; HJLS (highest error) cannot have the lowest CoT
    rng = np.random.default_rng(0)
    rows = [{"mode": m, "seed": 0, "speed_mps": float(np.float32(v)), "heading_deg": 45.0 * h,
             "tracking_error": base + 0.002 * rng.standard_normal(), "cot": 0.6 + 10 * base}
            for m, base in (("PLS", 0.01), ("PJS", 0.02), ("IJS", 0.03), ("HJLS", 0.04))
            for v in paper.SPEEDS for h in range(8)]
    tables.write_table(pd.DataFrame(rows), "tracking_headings", "t", tmp_path)
    res = claims.evaluate_claims(tmp_path)
    assert res["pls_tracks_best"].verdict == "PASS" and "paired t" in res["pls_tracks_best"].test
    assert res["hjls_lowest_cot"].verdict == "FAIL"
    assert claims.check_claims(tmp_path)["pls_tracks_best"] is True


# ---- policies, sim2sim ---------------------------------------------------------------------------------
def _policy(root: Path, mode: str, steps: int, passes: bool | None):
    d = root / mode / "seed0"
    d.mkdir(parents=True)
    (d / "params.npz").write_bytes(b"")
    (d / "meta.json").write_text(json.dumps({"mode": mode, "env_steps": steps, "device": "1x H100",
                                             "commit": "abc1234", "seed": 0}))
    if passes is not None:
        (d / "walking_check.json").write_text(json.dumps({"vx_mean": 0.49 if passes else 0.43, "fell": False,
                                                          "vel_error": 0.01 if passes else 0.068, "passes": passes}))


def test_policy_section_flags_under_trained(tmp_path):
    _policy(tmp_path / "pol", "PLS", 19_107_840, False)
    _policy(tmp_path / "pol", "P20", 393_216_000, True)
    _policy(tmp_path / "pol", "IJS", 393_216_000, None)
    pd.DataFrame([{"mode": "PLS", "scenario": "rough", "falls": 1, "trials": 1, "fall_time_s": 6.88,
                   "tracking_error": 0.0861}]).to_csv(tmp_path / "sim2sim.csv", index=False)
    text = report.write_vs_paper(tmp_path / "vs_paper.md", tmp_path, tmp_path / "pol")
    rows = {ln.split("|")[1].strip(): ln for ln in text.splitlines() if "/seed0 |" in ln}
    assert "**under-trained**: walking check failed; 19.1 M < 200 M env steps" in rows["PLS/seed0"]
    assert "| 1x H100 | abc1234 |" in rows["P20/seed0"] and rows["P20/seed0"].rstrip().endswith("| ok |")
    assert "no walking check" in rows["IJS/seed0"]
    assert "Not trained yet: P50, PJS, HJLS, PLS_blind." in text
    assert "| PLS | rough | 1 / 1 (1) | 6.88 | 0.0861 |" in text  # the sim-to-sim table is in the report


# ---- rewrite only on change ------------------------------------------------------------------------------
def test_unchanged_tables_and_report_keep_their_files(tmp_path):
    df = tables.speed_table(_raw({"PLS": 0.05}), "tracking_error", paper.TRACKING_ERROR)
    n1 = tables.write_table(df, "tracking", "vs_paper abc1234 | seeds: 1 | 2026-01-01", tmp_path)
    n2 = tables.write_table(df, "tracking", "vs_paper def5678+dirty | seeds: 1 | 2026-02-02", tmp_path)
    assert n1 == n2 and "abc1234" in (tmp_path / "tracking.meta.json").read_text()  # old commit/date kept
    n3 = tables.write_table(df, "tracking", "vs_paper def5678 | seeds: 3 | 2026-02-02", tmp_path)
    assert "seeds: 3" in n3 and "def5678" in (tmp_path / "tracking.meta.json").read_text()  # content changed
    n4 = tables.write_table(df.assign(ours_mean=0.06), "tracking", "vs_paper aaa9999 | seeds: 3 | 2026-03-03", tmp_path)
    assert "aaa9999" in n4 and "0.06" in (tmp_path / "tracking.csv").read_text()  # new numbers, new provenance

    md = tmp_path / "vs_paper.md"
    first = report.write_vs_paper(md, tmp_path, tmp_path / "none")
    fake = re.sub(r"Commit [^,]+, device (.*?), \d{4}-\d{2}-\d{2} \d{2}:\d{2} UTC",
                  r"Commit 0000000, device \1, 1999-01-01 00:00 UTC", first, count=1)
    assert fake != first
    md.write_text(fake)
    assert report.write_vs_paper(md, tmp_path, tmp_path / "none") == fake  # only commit/date differ: kept
    assert outputs.write_if_changed(tmp_path / "x.bin", b"1") and not outputs.write_if_changed(tmp_path / "x.bin", b"1")


def _nb(stdout: str, start: str, stderr: str):
    return {"cells": [{"cell_type": "code", "execution_count": 3, "source": "x", "id": start[-9:-1],
                       "metadata": {"execution": {"iopub.status.busy": start}, "papermill": {"duration": 1.0}},
                       "outputs": [{"output_type": "stream", "name": "stdout", "text": stdout},
                                   {"output_type": "stream", "name": "stderr", "text": stderr}]}],
            "metadata": {"papermill": {"start_time": start, "duration": 3.2}}, "nbformat": 4, "nbformat_minor": 5}


def test_executed_notebook_kept_when_only_execution_metadata_differs(tmp_path):
    dest, new = tmp_path / "dest.ipynb", tmp_path / "new.ipynb"
    dest.write_text(json.dumps(_nb("Commit abc1234 err 0.05", "2026-01-01T10:00:00Z", "100%| 1/1 [00:29, 29.5s/it]")))
    new.write_text(json.dumps(_nb("Commit def5678 err 0.05", "2026-02-02T11:11:11Z", "100%| 1/1 [00:31, 31.0s/it]")))
    before = dest.read_text()
    assert outputs.keep_notebook_if_same(new, dest) is False and dest.read_text() == before
    new.write_text(json.dumps(_nb("Commit def5678 err 0.06", "2026-02-02T11:11:11Z", "")))
    assert outputs.keep_notebook_if_same(new, dest) is True and "0.06" in dest.read_text()


def test_executed_notebook_shows_no_clone_folder(tmp_path):
    """Paths inside the checkout are written relative to it, so two clones' notebooks compare equal."""
    dest, new = tmp_path / "dest.ipynb", tmp_path / "new.ipynb"
    clone_a, clone_b = tmp_path / "clone_a", tmp_path / "clone_b"
    new.write_text(json.dumps(_nb(f"[PosixPath('{clone_a}/figures/x.png')]", "2026-01-01T10:00:00Z", "")))
    assert outputs.keep_notebook_if_same(new, dest, root=clone_a) is True
    assert str(clone_a) not in dest.read_text() and "PosixPath('figures/x.png')" in dest.read_text()
    new.write_text(json.dumps(_nb(f"[PosixPath('{clone_b}/figures/x.png')]", "2026-02-02T11:11:11Z", "")))
    assert outputs.keep_notebook_if_same(new, dest, root=clone_b) is False  # same notebook, other clone
    new.write_text(json.dumps(_nb(f"[PosixPath('{clone_b}/figures/y.png')]", "2026-02-02T11:11:11Z", "")))
    assert outputs.keep_notebook_if_same(new, dest, root=clone_b) is True


# ---- repeatability (same machine, bitwise) --------------------------------------------------------------
def test_table_step_is_bitwise_repeatable(tmp_path):
    import jax

    from vs_paper import checkpoint, pipeline, ppo
    from vs_paper.config import TrainConfig
    from vs_paper.env import EnvConfig

    params = ppo.init_params(jax.random.PRNGKey(0), 52, 63, 16, actor_out_scale=0.0)
    d = tmp_path / "pol" / "PLS" / "seed0"
    d.mkdir(parents=True)
    np.savez(d / "params.npz", **checkpoint.tree_to_arrays(params))
    (d / "env_config.json").write_text(json.dumps(checkpoint.config_to_dict(EnvConfig())))
    (d / "train_config.json").write_text(json.dumps(checkpoint.config_to_dict(TrainConfig())))
    (d / "meta.json").write_text(json.dumps({"mode": "PLS", "seed": 0, "obs_size": 52, "privileged_size": 63,
                                             "action_size": 16, "env_steps": 0, "iterations": 0}))
    for out in ("a", "b"):
        pipeline.tracking_and_cot(tmp_path / "pol", tmp_path / out, ("PLS",), seconds=0.3)
    for name in ("tracking_raw", "tracking", "cot"):
        a, b = (tmp_path / o / "tables" / f"{name}.csv" for o in ("a", "b"))
        assert a.read_bytes() == b.read_bytes(), name
    assert (tmp_path / "a" / "tracking_error.png").read_bytes() == (tmp_path / "b" / "tracking_error.png").read_bytes()


# ---- README ----------------------------------------------------------------------------------------------
def _clean_env():
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(JAX_PLATFORMS="cpu", MPLBACKEND="Agg")
    return env


def test_vs_paper_importable_outside_the_repo(tmp_path):
    r = subprocess.run([sys.executable, "-c", "import vs_paper.paper as p; print(p.__file__)"], cwd=tmp_path,
                       env=_clean_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, ("vs_paper is not installed in this venv: run `make venv` "
                               f"(pip install --no-deps -e .)\n{r.stderr[-2000:]}")


def test_readme_python_block_runs_as_written(tmp_path):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 1, "README should have exactly one python block (the one this test runs)"
    r = subprocess.run([sys.executable, "-c", blocks[0]], cwd=tmp_path, env=_clean_env(), capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, f"README's python block fails:\n{r.stderr[-3000:]}"
    assert "Failed to import warp" not in r.stdout + r.stderr  # vs_paper/__init__ silences mjx's warp notice


def test_tables_give_t_intervals_over_seeds():
    """Three seeds: the speed table's and the push table's intervals over seeds are the Student-t ones;
    one seed gives no interval (NaN), and the markdown says so instead of printing one."""
    from scipy import stats

    vals = [0.02, 0.03, 0.04]
    raw = pd.DataFrame([{"mode": "PLS", "seed": s, "speed_mps": 0.5, "tracking_error": v, "n_runs": 8}
                        for s, v in enumerate(vals)] + [{"mode": "PJS", "seed": 0, "speed_mps": 0.5,
                                                         "tracking_error": 0.05, "n_runs": 8}])
    tr = tables.speed_table(raw, "tracking_error", {}).set_index("mode")
    h = stats.t.ppf(0.975, 2) * np.std(vals, ddof=1) / np.sqrt(3)
    assert tr.at["PLS", "ours_ci_low"] == pytest.approx(0.03 - h) and tr.at["PLS", "ours_ci_high"] == pytest.approx(0.03 + h)
    assert math.isnan(tr.at["PJS", "ours_ci_low"])
    md = report._speed_md(tr.reset_index())
    assert f"[{0.03 - h:#.3g}, {0.03 + h:#.3g}]" in md and "1 seed: no CI" in md
    # push: seeds with 100 %, 50 % and 0 % success below 100 N
    trials = [{"force": np.full(4, 80.0), "angle": np.zeros(4), "success": np.array(ok)}
              for ok in ([1, 1, 1, 1], [1, 1, 0, 0], [0, 0, 0, 0])]
    pt = tables.push_success_table({"PLS": trials}).iloc[0]
    h = stats.t.ppf(0.975, 2) * 50.0 / np.sqrt(3)
    assert pt["seed_mean"] == pytest.approx(50.0) and pt["seed_ci_high"] == pytest.approx(50.0 + h)
    assert pt["ours"] == pytest.approx(50.0) and pt["n_trials"] == 12 and pt["n_seeds"] == 3


def test_training_note_groups_equal_facts(tmp_path):
    """21 policies trained in two stretches give two clauses, naming the seeds, not one per policy; a
    policy that differs is named with its own facts, and a missing meta.json shows as unknown."""
    modes = ("P20", "PLS", "IJS")

    def put(mode, seed, steps, commit):
        d = tmp_path / mode / f"seed{seed}"
        d.mkdir(parents=True)
        (d / "params.npz").write_bytes(b"")
        if steps is not None:
            (d / "meta.json").write_text(json.dumps({"env_steps": steps, "device": "1x GPU", "commit": commit}))

    for m in modes:
        put(m, 0, 202_500_000, "aaa")
        put(m, 1, 121_700_000, "bbb")
        put(m, 2, 121_700_000 if m != "IJS" else 91_600_000, "bbb" if m != "IJS" else "c" * 40)
    found = policies.find_policies(tmp_path, modes)
    note = policies.training_note(found)
    assert note.split("; ") == ["seed0 of all 3 policies: 202.5 M env steps on 1x GPU at aaa",
                                "seed1 of all 3 policies: 121.7 M env steps on 1x GPU at bbb",
                                "seed2 of P20 PLS: 121.7 M env steps on 1x GPU at bbb",
                                "seed2 of IJS: 91.6 M env steps on 1x GPU at ccccccc"]  # full SHA shown short
    (tmp_path / "IJS" / "seed2" / "meta.json").write_text(json.dumps({"env_steps": 121_700_000, "device": "1x GPU",
                                                                    "commit": "bbb"}))
    assert policies.training_note(found).split("; ")[1:] == ["seed1, seed2 of all 3 policies: 121.7 M env steps on 1x GPU at bbb"]
    (tmp_path / "PLS" / "seed1" / "meta.json").unlink()
    assert "seed1 of PLS: ? env steps on ? at ?" in policies.training_note(policies.find_policies(tmp_path, modes))


def test_provenance_says_seeds_per_mode():
    assert "seeds: 3 per mode |" in provenance.provenance({"P20": 3, "PLS": 3}, 8)
    assert "seeds: P20 3, PLS 1 |" in provenance.provenance({"P20": 3, "PLS": 1}, 8)
    assert "seeds: [0] |" in provenance.provenance("[0]")


def test_push_claim_over_seeds(tmp_path):
    """Three seeds a mode: the seeds decide. A P20 whose seeds spread by 15 points makes 'every VS mode
    beats P20' inconclusive over seeds although the pooled trials of these policies show it (PASS)."""
    def seeded(rates, sd):
        df = _push_df(rates)
        return df.assign(seed_mean=df["ours"], ours_sd_over_seeds=[sd.get(m, 1.0) for m in df["mode"]], n_seeds=3)

    tables.write_table(seeded(VIC_GOOD, {}), "push_success", "p", tmp_path)
    r = claims.evaluate_claims(tmp_path)["vic_beats_p20_push"]
    assert r.verdict == "PASS" and "over seeds" in r.test and r.n.startswith("3 seeds per mode")
    assert r.these_policies.startswith("PASS (Newcombe")
    # IJS is clearly the most robust in VIC_GOOD, over seeds as over trials
    assert claims.evaluate_claims(tmp_path)["ijs_most_robust"].verdict == "PASS"
    tables.write_table(seeded(VIC_GOOD, {"P20": 15.0}), "push_success", "p", tmp_path)
    r = claims.evaluate_claims(tmp_path)["vic_beats_p20_push"]
    assert r.verdict == "inconclusive" and r.these_policies.startswith("PASS")
    md = report.write_vs_paper(tmp_path / "vs_paper.md", tmp_path, tmp_path / "no_policies")
    assert "| on these policies only |" in md and "PASS (Newcombe" in md


def test_speed_claim_over_seeds(tmp_path):
    """With 3 seeds the Welch interval over seeds decides and the heading-level test is given beside it:
    PLS 0.01 ± 0.001 against the others 0.02–0.04 passes; with PLS's seeds spread widely it cannot."""
    rng = np.random.default_rng(1)
    base = {"PLS": 0.01, "PJS": 0.02, "IJS": 0.03, "HJLS": 0.04}

    def verdict(spread):
        rows = [{"mode": m, "seed": s, "speed_mps": float(np.float32(v)), "heading_deg": 45.0 * h,
                 "tracking_error": b + spread.get(m, 0.001) * off + 0.0005 * rng.standard_normal(), "cot": 0.6}
                for m, b in base.items() for s, off in enumerate((-1.0, 0.0, 1.0))
                for v in paper.SPEEDS for h in range(8)]
        heads = pd.DataFrame(rows)
        per_seed = heads.groupby(["mode", "seed", "speed_mps"], sort=False)["tracking_error"].mean().reset_index()
        tables.write_table(heads, "tracking_headings", "t", tmp_path)
        tables.write_table(tables.speed_table(per_seed.assign(n_runs=8), "tracking_error", paper.TRACKING_ERROR),
                           "tracking", "t", tmp_path)
        return claims.evaluate_claims(tmp_path)["pls_tracks_best"]

    r = verdict({})
    assert r.verdict == "PASS" and "Welch t-interval over seeds" in r.test and r.n == "3 seed(s) per mode"
    assert r.these_policies.startswith("PASS (paired t-interval over headings")
    r = verdict({"PLS": 0.012})  # PLS seeds at about -0.002, 0.01, 0.022: over seeds PLS is not clearly best
    assert r.verdict == "inconclusive" and r.these_policies.startswith("PASS")


def test_intervals_over_seeds_are_cut_to_what_the_quantity_can_be(tmp_path):
    """A success rate's t interval over 3 spread seeds may pass 100 % and a tracking error's may go below
    0: the page shows them cut there (the CSV keeps the interval as computed)."""
    push = _push_df({"PLS": (1.0, 0.99, 0.97, 0.93, 0.88)}).assign(seed_mean=97.0, seed_ci_low=85.0,
                                                                    seed_ci_high=109.0, n_seeds=3)
    assert "97.0 [85.0, 100.0]" in report._push_md(push, with_paper=True)
    speed = pd.DataFrame([{"mode": "P20", "speed_mps": 0.5, "paper": 0.049, "ours_mean": 0.085, "ours_ci_low": -0.151,
                           "ours_ci_high": 0.321, "n_seeds": 3, "n_runs": 24}])
    assert "0.0850 [0.00, 0.321]" in report._speed_md(speed)


def test_sim2sim_and_payload_over_seeds(tmp_path):
    """Three seeds a mode: the page sums the falls and averages the rest over seeds, and the payload
    claim takes each trained policy (mode × seed) as one unit."""
    sims = pd.DataFrame([{"mode": "PLS", "seed": s, "scenario": "push", "falls": int(s == 2), "trials": 1,
                          "fall_time_s": 4.0 if s == 2 else math.nan, "tracking_error": 0.01 * (s + 1)}
                         for s in range(3)])
    tables.write_table(sims, "sim2sim", "p", tmp_path)
    deltas = {"PJS": (2.0, 3.0, 4.0), "PLS": (1.0, 2.0, 3.0), "IJS": (2.0, 2.5, 3.0), "HJLS": (0.5, 1.0, 1.5)}
    pay = pd.DataFrame([{"mode": m, "seed": s, "group": g, "kp_0kg": 20.0, "kp_5kg": 20.0 + d[s],
                         "fell_0kg": False, "fell_5kg": s == 0 and m == "PLS"}
                        for m, d in deltas.items() for s in range(3) for g in ("hip", "thigh", "calf")])
    tables.write_table(pay, "payload_stiffness", "p", tmp_path)
    text = report.write_vs_paper(tmp_path / "vs_paper.md", tmp_path, tmp_path / "no_policies")
    assert "| PLS | push | 1 / 3 (3) | 4.00 | 0.0200 |" in text
    assert "| PLS | hip | 20.0 | 22.0 | +2.00 | 0 / 1 (3) |" in text
    r = claims.evaluate_claims(tmp_path)["payload_raises_stiffness"]
    assert r.verdict == "PASS" and "mode × seed" in r.test and r.n.startswith("12 policies (4 modes × 3 seed(s))")
    # half of the policies lower their stiffness: no longer a supported claim
    pay2 = pay.assign(kp_5kg=np.where(pay["seed"] == 0, 17.0, pay["kp_5kg"]))
    tables.write_table(pay2, "payload_stiffness", "p", tmp_path)
    assert claims.evaluate_claims(tmp_path)["payload_raises_stiffness"].verdict == "inconclusive"


def test_short_commit_shortens_only_full_shas():
    """A GPU job's meta.json holds the full SHA passed in with COMMIT; tables show git's 7 characters,
    and leave short SHAs, dirty markers and unknowns as they are."""
    sha = "0c024573cbe9b702e83a329b1df90a6faf9271db"
    assert provenance.short_commit(sha) == "0c02457"
    for kept in ("ced7495", "ced7495+dirty", "?", "unknown", sha + "+dirty"):
        assert provenance.short_commit(kept) == kept


# ---- a failed training run: named, and every seed-averaged table given without it ------------------------
def _trained(root: Path, mode: str, seed: int, diverges: bool, n=200):
    """A policy folder whose metrics.csv learns (entropy falls, long episodes) or diverges (entropy
    rises, falls early, large velocity error), as P20 seed 0 did."""
    d = root / mode / f"seed{seed}"
    d.mkdir(parents=True)
    (d / "params.npz").write_bytes(b"")
    (d / "meta.json").write_text(json.dumps({"mode": mode, "seed": seed, "env_steps": 202_506_240, "action_size": 12,
                                             "device": "1x H100", "commit": "abc1234"}))
    lines = ["clipped_reward_frac,entropy,episode_length,iteration,vel_error"]
    for i in range(n):
        t = i / (n - 1)
        ent, length, err, clip = (8.7 + 4.9 * t, 200.0, 0.48, 0.47) if diverges else (8.7 - 4.5 * t, 620.0, 0.18, 0.02)
        lines.append(f"{clip},{ent},{length},{i + 1},{err}")
    (d / "metrics.csv").write_text("\n".join(lines) + "\n")


def _failed_p20_tables(tables_dir: Path):
    """Per-seed and seed-averaged tables of P20 (seed 0 bad) and PLS, as the notebooks write them."""
    errs = {("P20", 0): 0.5, ("P20", 1): 0.03, ("P20", 2): 0.04, ("PLS", 0): 0.02, ("PLS", 1): 0.03, ("PLS", 2): 0.04}
    raw = pd.DataFrame([{"mode": m, "seed": s, "speed_mps": float(np.float32(v)), "tracking_error": e,
                         "cot": 0.5 + e, "n_runs": 8} for (m, s), e in errs.items() for v in paper.SPEEDS])
    tables.write_table(raw, "tracking_raw", "t", tables_dir)
    tables.write_table(tables.speed_table(raw, "tracking_error", paper.TRACKING_ERROR), "tracking", "t", tables_dir)
    force = np.linspace(50.0, 299.0, 40)
    trials = {m: [{"force": force, "angle": np.zeros(40), "success": force < (120.0 if (m, s) == ("P20", 0) else 250.0)}
                  for s in range(3)] for m in ("P20", "PLS")}
    tables.write_table(tables.push_success_table(trials), "push_success", "p", tables_dir)
    tables.write_table(pd.concat([pd.DataFrame({"mode": m, "seed": s, **t}) for m, ts in trials.items()
                                  for s, t in enumerate(ts)]), "push_success_trials", "p", tables_dir)
    tables.write_table(pd.DataFrame([{"mode": m, "seed": s, "scenario": "push", "falls": int((m, s) == ("P20", 0)),
                                      "trials": 1, "fall_time_s": 3.5 if (m, s) == ("P20", 0) else math.nan,
                                      "tracking_error": errs[(m, s)]} for (m, s) in errs]), "sim2sim", "s", tables_dir)


def test_a_failed_run_is_named_and_every_seed_averaged_table_gives_its_mode_without_it(tmp_path):
    pol, tab = tmp_path / "pol", tmp_path / "tables"
    for m in ("P20", "PLS"):
        for s in range(3):
            _trained(pol, m, s, diverges=(m, s) == ("P20", 0))
    _failed_p20_tables(tab)
    text = report.write_vs_paper(tmp_path / "vs_paper.md", tab, pol)
    policy_part = text.split("### Training health")[0]
    rows = {ln.split("|")[1].strip(): ln for ln in policy_part.splitlines() if ln.startswith("| P20/seed")}
    assert "**training failed**" in rows["P20/seed0"] and "failed" not in rows["P20/seed1"]
    assert "| P20/seed0 | **failed** | 200 | 200 |" in text and "| P20/seed1 | converged |" in text
    assert text.count("**Averages in a failed training run** (P20 seed 0; see Training health)") == 3
    track = text.split("## Velocity tracking error")[1].split("\n## ")[0]
    p20 = [ln for ln in track.splitlines() if ln.startswith("| P20 |")]
    assert len(p20) == 3 and all("| 0.190 [" in ln and "3 × 8" in ln for ln in p20)  # all seeds: (0.5+0.03+0.04)/3
    # converged seeds 1, 2: mean 0.035, t interval over 2 seeds ±0.0635, cut at 0; Δ against the paper's 0.049
    assert p20[0].endswith("| 0.0350 [0.00, 0.0985] over 2 seeds, Δ -0.0140 |")
    assert all("| 0.0350 [0.00, 0.0985] over 2 seeds" in ln for ln in p20)
    assert all(ln.endswith("| = all seeds |") for ln in track.splitlines() if ln.startswith("| PLS |"))
    push = [ln for ln in text.split("## Push recovery success [%], narrow DR")[1].splitlines() if ln.startswith("| P20 | <300")]
    assert len(push) == 1 and "pooled 80.0 [" in push[0] and "(2)" in push[0]  # 32 of 40 pushes below 250 N
    assert "| P20 | push | 1 / 3 (3) | 3.50 | 0.190 | 0 / 2 (2), 0.0350 m/s |" in text
    tol = text.split("## Within the paper's tolerances")[1].split("\n## ")[0]
    assert "Over the converged seeds only (P20 without seed 0, whose training failed)" in tol
    assert "- tracking P20 at 1 m/s: all seeds 0.1900" in tol and "now within" in tol
    claims_md = text.split("## The paper's claims")[1]
    assert "| converged seeds only |" in claims_md and "The last column tests each claim" in claims_md


def test_converged_tables_keep_the_written_rows_of_healthy_modes_and_need_the_per_seed_rows(tmp_path):
    _failed_p20_tables(tmp_path)
    failed = frozenset({("P20", 0)})
    assert tables.failed_members("tracking", tmp_path, failed) == {"P20": [0]}
    assert tables.failed_members("tracking", tmp_path, frozenset({("P20", 7)})) == {}
    written, conv = tables.read_table("tracking", tmp_path), tables.read_converged("tracking", tmp_path, failed)
    pd.testing.assert_frame_equal(conv[conv["mode"] == "PLS"].reset_index(drop=True),
                                  written[written["mode"] == "PLS"].reset_index(drop=True))
    p20 = conv[conv["mode"] == "P20"]
    assert list(p20["n_seeds"]) == [2, 2, 2] and p20["ours_mean"].tolist() == pytest.approx([0.035] * 3)
    assert tables.read_converged("tracking", tmp_path) is not None  # nothing failed: the table as written
    assert len(tables.read_converged("push_success_trials", tmp_path, failed)) == 5 * 40
    assert tables.averaged("sim2sim", tmp_path, failed).set_index("mode").at["P20", "falls"] == 0
    every = frozenset({("P20", 0), ("P20", 1), ("P20", 2)})  # no converged seed left: no P20 rows, said so
    assert set(tables.read_converged("tracking", tmp_path, every)["mode"]) == {"PLS"}
    assert "| no converged seed |" in report._seed_section("tracking", tmp_path, every, report.SPEED)[-1]
    (tmp_path / "tracking_raw.csv").unlink()  # no per-seed rows: P20 cannot be averaged again
    assert tables.read_converged("tracking", tmp_path, failed) is None
    lines = report._seed_section("tracking", tmp_path, failed, report.SPEED)
    assert "need figures/tables/tracking_raw.csv, which is missing" in lines[0]
    assert all(ln.endswith("| — |") for ln in lines[-1].splitlines() if ln.startswith("| P20 |"))


def test_the_committed_executed_notebooks_run_the_notebook_sources_of_this_commit():
    """make paper keeps an executed notebook only if nothing but its timings changed: a committed one whose
    cells are not the source's any more makes a fresh clone's make paper end in "6 different" (exit 2).
    Every cell but papermill's injected parameters is the jupytext cell of notebooks/<name>.py."""
    import jupytext

    root = Path(__file__).resolve().parents[1]
    sources = sorted((root / "notebooks").glob("[0-9][0-9]_*.py"))
    assert len(sources) >= 6
    for py in sources:
        executed = json.loads((root / "figures" / "notebooks" / f"{py.stem}.ipynb").read_text())
        got = [(c["cell_type"], "".join(c["source"])) for c in executed["cells"]
               if "injected-parameters" not in c.get("metadata", {}).get("tags", [])]
        assert got == [(c.cell_type, c.source) for c in jupytext.read(py).cells], (
            f"figures/notebooks/{py.stem}.ipynb was executed from another version of {py.relative_to(root)}: "
            "run make paper and commit it")
