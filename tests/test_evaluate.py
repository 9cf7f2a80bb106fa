"""Evaluation protocols on a standing (untrained) policy and on synthetic trials."""
import math

import jax
import numpy as np
import pytest

from vs_paper import claims, evaluate, paper, ppo, report, stats, tables


@pytest.fixture(scope="module")
def standing():
    # actor output scale 0 -> action 0 -> default pose with Kp 40: the robot stands still
    return ppo.init_params(jax.random.PRNGKey(0), 52, 63, 16, actor_out_scale=0.0)


def test_tracking_of_a_standing_policy(standing):
    rows = evaluate.tracking("PLS", standing, speeds=(0.5,), n_headings=2, seconds=2.0)
    r = rows[0]
    assert r["n_runs"] == 2 and r["falls"] == 0
    assert 0.42 < r["tracking_error"] <= 0.5  # it stands (after settling from z 0.32), so error ≈ c
    assert r["cot"] >= 0 and math.isfinite(r["cot"])


def test_push_trials_and_table(standing):
    t = evaluate.push_trials("PLS", standing, n_trials=6, batch=3, domain_rand=False)
    assert t["force"].shape == (6,) and ((t["force"] >= 50) & (t["force"] <= 300)).all()
    assert ((t["angle"] >= 0) & (t["angle"] <= 2 * np.pi)).all()
    again = evaluate.push_trials("PLS", standing, n_trials=6, batch=3, domain_rand=False)
    np.testing.assert_array_equal(t["success"], again["success"])  # deterministic for a seed
    np.testing.assert_allclose(t["force"], again["force"])
    rows = stats.push_table(t)  # the paper's cumulative "< F" bins, from these very trials
    assert [r["n_trials"] for r in rows] == [int((t["force"] < b).sum()) for b in paper.FORCE_BINS]
    for r, b in zip(rows, paper.FORCE_BINS):
        if r["n_trials"]:
            assert r["ours"] == pytest.approx(100.0 * t["success"][t["force"] < b].mean())


def test_svm_boundary_follows_the_data():
    rng = np.random.default_rng(0)
    f = rng.uniform(50, 300, 600)
    a = rng.uniform(0, 2 * np.pi, 600)
    limit = 150 + 100 * np.abs(np.cos(a))  # strong along the walking axis, weak from the side
    th, r = evaluate.push_boundary({"force": f, "angle": a, "success": f < limit})
    front = np.nanmean(r[(np.abs(np.cos(th)) > 0.9)])
    side = np.nanmean(r[(np.abs(np.cos(th)) < 0.3)])
    assert front > side + 40


def test_stiffness_trace_shapes(standing):
    tr = evaluate.stiffness_trace("PLS", standing, seconds=0.4, push_step=5)
    assert tr["kp"].shape == (20, 12) and tr["t"][0] == pytest.approx(0.02)
    assert np.isfinite(tr["kp"][:5]).all()  # before the push nothing has ended: every row is data
    np.testing.assert_allclose(tr["kp"][~np.isnan(tr["kp"][:, 0])], 40.0, atol=1e-4)


def test_stiffness_trace_after_a_fall(standing):
    """A push far beyond recovery: the trace stops (NaN) after the fall and says when it happened."""
    tr = evaluate.stiffness_trace("PLS", standing, force=3000.0, seconds=1.0, push_step=5)
    assert tr["fell"] and 0.1 < tr["fall_time"] < 1.0
    i = int(np.argmax(tr["t"] >= tr["fall_time"]))
    assert np.isfinite(tr["kp"][: i + 1]).all() and np.isnan(tr["kp"][i + 1:]).all()


def test_report_tables_and_claims(tmp_path):
    import pandas as pd

    raw = pd.DataFrame([{"mode": m, "seed": s, "speed_mps": v, "tracking_error": e, "cot": 0.5, "n_runs": 8}
                        for m, e in (("PLS", 0.01), ("PJS", 0.02), ("IJS", 0.03), ("HJLS", 0.04))
                        for s in (0, 1) for v in (0.5, 0.8, 1.0)])
    tr = tables.speed_table(raw, "tracking_error", {"PLS": (0.0132, 0.01448, 0.0191)})
    row = tr[(tr["mode"] == "PLS") & (tr["speed_mps"] == 0.5)].iloc[0]
    assert row["paper"] == pytest.approx(0.0132) and row["ours_mean"] == pytest.approx(0.01) and row["n_seeds"] == 2
    tables.write_table(tr, "tracking", "test", tmp_path)
    verdicts = claims.check_claims(tmp_path)
    assert verdicts["pls_tracks_best"] is True and verdicts["hjls_lowest_cot"] is None
    text = report.write_vs_paper(tmp_path / "vs_paper.md", tmp_path)
    assert "| PLS | 0.5 | 0.0132 |" in text and "PASS" in text


# ---- speed-ups keep results bitwise (fixed small cases against the plain implementation) -----------
POLICY = "data/policies/PLS/seed0"


@pytest.fixture(scope="module")
def trained():
    from vs_paper.checkpoint import load_policy

    params, env_cfg, _, meta = load_policy(POLICY)
    return meta["mode"], params, env_cfg


def _push_env(mode, env_cfg, dr=True):
    from vs_paper import randomization

    return evaluate._env_for(mode, env_cfg, "mjx", domain_rand=randomization.PUSH_TEST_DR if dr else randomization.off(),
                             push=randomization.PUSH_TEST, command=(0.3, 0.0, 0.0))


def _same(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    return len(la) == len(lb) and all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True) for x, y in zip(la, lb))


def test_lean_rollout_is_bitwise_the_full_rollout(trained):
    # narrow DR: noise, delay and randomized masses all exercised; a push lands inside the 180 steps
    mode, params, env_cfg = trained
    env = _push_env(mode, env_cfg)
    states = evaluate._reset(env, 4, 3)
    rec_keys = ("v_body", "power", "kp", "terminated")
    padded = env.params(params)
    full_final, full = jax.jit(lambda s: evaluate.rollout(env.env, padded, s, 180, rec_keys, env.task))(states)
    (ps, info, obs, fell), lean = env.run(180, rec_keys)(params, states)
    assert _same(full_final.pipeline_state, ps) and _same(full_final.info, info)
    assert _same(full_final.obs["state"], obs)
    assert _same({k: full[k] for k in rec_keys}, lean)
    np.testing.assert_array_equal(np.asarray(fell), np.asarray(full["terminated"]).sum(axis=0) > 0)


def test_push_trials_match_the_reference_loop(trained):
    # the loop evaluate.push_trials ran before (params baked into the program, full state carried)
    mode, params, env_cfg = trained
    env = _push_env(mode, env_cfg)
    run = jax.jit(lambda s: evaluate.rollout(env.env, env.params(params), s, 250, (), env.task))
    ref = {"force": [], "angle": [], "success": []}
    for start in (0, 3):
        states = evaluate._reset(env, 3, 7 * 100_003 + start)
        ref["force"].append(np.asarray(states.info["push_mag"]))
        ref["angle"].append(np.asarray(states.info["push_angle"]))
        ref["success"].append(np.asarray(run(states)[1]["terminated"]).sum(axis=0) == 0)
    got = evaluate.push_trials(mode, params, n_trials=6, batch=3, seed=7, base_config=env_cfg, engine="mjx")
    for k in ref:
        np.testing.assert_array_equal(got[k], np.concatenate(ref[k]))


def test_one_program_serves_every_policy_and_mode(standing):
    other = jax.tree.map(lambda x: x + 0.0, ppo.init_params(jax.random.PRNGKey(1), 52, 63, 16))
    evaluate.stiffness_trace("PLS", standing, seconds=0.2, push_step=5)
    n_fns = len(evaluate._RUNS)
    fn = next(reversed(evaluate._RUNS.values()))
    evaluate.stiffness_trace("PLS", other, seconds=0.2, push_step=5)
    p20 = ppo.init_params(jax.random.PRNGKey(2), 48, 59, 12)  # another mode, another action size
    evaluate.stiffness_trace("P20", p20, seconds=0.2, push_step=5)
    from vs_paper.policy_settings import PolicySettings

    blind = evaluate._env_for(PolicySettings("PLS", blind=True), None)
    assert float(blind.task.blind) == 1.0 and blind.env is evaluate._env_for("PLS", None).env
    assert len(evaluate._RUNS) == n_fns and fn.n_programs() == 1  # no new env, no recompilation
    with pytest.raises(ValueError, match="wrong mode"):
        evaluate.stiffness_trace("IJS", standing, seconds=0.2, push_step=5)


def test_padded_program_follows_the_modes_own_env(trained):
    """The shared padded program steps a policy as the mode's own (unpadded) env does: DR off, the
    same trajectory up to float rounding over 1 s."""
    from vs_paper.env import make_env

    mode, params, env_cfg = trained
    ev = evaluate._env_for(mode, env_cfg, "mjx", command=(0.5, 0.0, 0.0))
    own = make_env(mode, ev.config)
    assert ev.env.action_size > own.action_size  # PLS (16) inside the 24-action program
    _, rec_own = jax.jit(lambda s: evaluate.rollout(own, params, s, 50, ("v_body", "kp")))(evaluate._reset(own, 2, 0))
    _, rec_pad = ev.run(50, ("v_body", "kp"))(params, ev.reset(2, 0))
    np.testing.assert_allclose(np.asarray(rec_pad["v_body"]), np.asarray(rec_own["v_body"]), atol=2e-3)
    np.testing.assert_allclose(np.asarray(rec_pad["kp"]), np.asarray(rec_own["kp"]), atol=0.05)


def test_tracking_reports_per_heading_values(standing):
    r = evaluate.tracking("PLS", standing, speeds=(0.5,), n_headings=2, seconds=1.0)[0]
    assert len(r["heading_tracking_error"]) == 2 and len(r["heading_cot"]) == 2
    assert r["tracking_error"] == pytest.approx(np.mean(r["heading_tracking_error"]))
    assert r["cot"] == pytest.approx(np.mean(r["heading_cot"]))


def _ring_trials(n=800, seed=0):
    rng = np.random.default_rng(seed)
    f = rng.uniform(50, 300, n)
    a = rng.uniform(0, 2 * np.pi, n)
    return {"force": f, "angle": a, "success": f < 150 + 100 * np.abs(np.cos(a))}


def test_svm_boundary_is_calibrated_without_deprecated_options():
    import warnings

    t = _ring_trials()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no FutureWarning/DeprecationWarning (SVC probability=True is deprecated)
        th, r = evaluate.push_boundary(t)
    assert np.isfinite(r).all()
    assert np.all((r > 50) & (r < 300))
    assert np.mean(r[np.abs(np.cos(th)) > 0.9]) > np.mean(r[np.abs(np.cos(th)) < 0.3]) + 40
    th2, r2 = evaluate.push_boundary(t)
    np.testing.assert_array_equal(r, r2)  # deterministic
    # a single failure (no cross-validation possible) still gives a boundary
    one = {"force": np.array([60.0, 100, 200, 290]), "angle": np.zeros(4), "success": np.array([1, 1, 1, 0], bool)}
    assert evaluate.push_boundary(one)[1].shape == (100,)


def test_svm_boundary_close_to_libsvm_platt_scaling():
    import warnings

    import sklearn
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    if tuple(int(x) for x in sklearn.__version__.split(".")[:2]) >= (1, 11):
        pytest.skip("SVC(probability=True) removed")
    t = _ring_trials()
    th, r = evaluate.push_boundary(t)
    # the old fit, inlined
    rng = np.random.default_rng(0)
    keep = t["force"] >= 50
    rr = np.concatenate([t["force"][keep], rng.uniform(0, 50, 100)])
    tt = np.concatenate([t["angle"][keep], rng.uniform(0, 2 * np.pi, 100)])
    y = np.concatenate([t["success"][keep], np.ones(100, bool)]).astype(int)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # deprecated in 1.9: the point of the replacement
        old = make_pipeline(StandardScaler(), SVC(kernel="rbf", C=0.4, gamma=0.1, probability=True, random_state=0))
        old.fit(np.stack([rr, np.sin(tt), np.cos(tt)], axis=1), y)
    radii = np.linspace(0, rr.max(), 100)
    R, T = np.meshgrid(radii, th)
    p = old.predict_proba(np.stack([R.ravel(), np.sin(T.ravel()), np.cos(T.ravel())], axis=1))[:, 1].reshape(R.shape)
    r_old = np.array([radii[np.argmin(row >= 0.9) - 1] if row[0] >= 0.9 and not (row >= 0.9).all() else np.nan
                      for row in p])
    assert np.nanmean(np.abs(r - r_old)) < 10.0  # [N]; grid step is 3 N



def test_dr_off_push_trials_share_the_pre_push_walk(trained):
    """DR off: walking once to the earliest push step, then each trial from there, is the full trial.

    Compared one trial at a time (batch of one, the shared walk's layout) against the plain 250-step
    rollout from its own reset: the final carries must agree bitwise, whatever the push step."""
    mode, params, env_cfg = trained
    env = _push_env(mode, env_cfg, dr=False)
    finish = evaluate._walk_then_push(env, params, 250)
    full = env.run(250, ())
    states = evaluate._reset(env, 3, 11)
    assert len(set(np.asarray(states.info["push_at"]).tolist())) == 3  # three different push steps
    outcomes = []
    for i in range(3):
        s = jax.tree.map(lambda x: x[i:i + 1], states)
        ref, got = full(params, s)[0], finish(s)
        assert _same(ref, got)  # pipeline state, info (PRNG key, post-fall draws), observation, fell
        outcomes.append(bool(ref[3][0]))
    assert len(set(outcomes)) == 2  # both a recovery and a fall among them
    # and push_trials uses it: its DR-off outcomes are those of the shared walk on the same draws
    t = evaluate.push_trials(mode, params, n_trials=3, batch=3, domain_rand=False, seed=0, base_config=env_cfg,
                             engine="mjx")
    np.testing.assert_array_equal(t["success"], ~np.asarray(finish(evaluate._reset(env, 3, 0))[3]))


def test_shared_walk_refuses_randomized_trials(trained):
    mode, params, env_cfg = trained
    with pytest.raises(ValueError, match="DR off"):
        evaluate._walk_then_push(_push_env(mode, env_cfg, dr=True), params, 250)
