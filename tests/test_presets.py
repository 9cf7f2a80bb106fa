"""Training presets (vs_paper.presets): the authors'-code preset's every value, what each new switch does in
the env and the trainer, the CLI's --preset, and the experiment's job of two programs."""
import json
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vs_paper import jobs, presets, randomization, rewards
from vs_paper.config import TrainConfig
from vs_paper.env import EnvConfig, make_env
from vs_paper.policy_settings import PolicySettings
from vs_paper.training import cli
from vs_paper.training.iteration import make_iteration, make_optimizer, start_carry

ROOT = Path(__file__).parents[1]

#: the authors' code as it ran for the paper (docs/model.md §12; their config files' values), written out
#: here once more on purpose: the preset must say the same
AUTHORS = {
    "action_rate": -0.002, "feet_air_time": 0.5, "power_distribution": -5e-6, "foot_clearance": 0.0,
}


def test_the_authors_code_preset_sets_each_of_their_values():
    e, t, own = presets.configs("authors_code")
    d, dt, dp = EnvConfig(), TrainConfig(), PolicySettings()
    for term, w in AUTHORS.items():
        assert e.reward_weights[term] == w != d.reward_weights[term]
    others = {k: v for k, v in e.reward_weights.items() if k not in AUTHORS}
    assert others == {k: v for k, v in d.reward_weights.items() if k not in AUTHORS}
    rp = e.reward_params
    assert (rp.move_gate, rp.move_gate_rule, rp.com_squared) == (0.05, "any", False)
    assert own == PolicySettings(saturate_kp=False, kp_limit_units="nm_per_rad")  # each policy's own, unclipped
    assert e.command_interval == 500 and e.episode_length > 50 * 48  # no time-out
    dr = e.domain_rand
    assert (dr.delay_substeps_min, dr.delay_substeps_max, dr.gain_factors_fixed_only, dr.draw, dr.shared_draw) == \
        (1, 2, True, "run", True)
    assert (t.init_std, t.num_minibatches, t.actor_out_scale, t.critic_input) == (1.0, 4, 1.0, "stale")
    # everything else is ours
    assert e.push == d.push and e.command_range == d.command_range and e.floor_reward == d.floor_reward
    assert (t.num_envs, t.unroll_length, t.learning_rate, t.num_epochs) == (dt.num_envs, dt.unroll_length,
                                                                             dt.learning_rate, dt.num_epochs)
    assert presets.configs("ours") == (d, dt, dp)
    assert presets.matching(e, t, own) == ["authors_code"] and presets.matching(d, dt, dp) == ["ours"]
    assert presets.matching(e, t, dp) == []  # clipped Kp: not quite the authors' code
    mixed = presets.configs("ours", {"num_minibatches": 4})
    assert presets.matching(*mixed) == []  # half of one preset is neither
    with pytest.raises(ValueError, match="valid presets are ours, authors_code"):
        presets.overrides("paper")


def test_the_move_gate_rules_and_the_unsquared_com():
    paper, code = rewards.RewardParams(), rewards.RewardParams(move_gate=0.05, move_gate_rule="any")
    cmd = jnp.array([0.06, 0.0, 0.0])  # moving for the code's gate, standing for the paper's
    assert not bool(rewards.moving(cmd, paper)) and bool(rewards.moving(cmd, code))
    cmd = jnp.array([0.04, 0.04, 0.04])  # ‖cmd‖ = 0.069 < 0.1, each component under 0.05
    assert not bool(rewards.moving(cmd, paper)) and not bool(rewards.moving(cmd, code))
    assert bool(rewards.moving(jnp.array([0.0, 0.0, 0.2]), paper))
    with pytest.raises(ValueError, match="move_gate_rule"):
        rewards.RewardParams(move_gate_rule="all")
    x = _inputs(com=jnp.array([0.3, 0.4, 0.3]))
    assert float(rewards.com(x, paper)) == pytest.approx(0.25)
    assert float(rewards.com(x, rewards.RewardParams(com_squared=False))) == pytest.approx(0.5)


def _inputs(**changes) -> rewards.RewardInputs:
    z3, z12 = jnp.zeros(3), jnp.zeros(12)
    base = dict(command=z3, lin_vel_body=z3, ang_vel_body=z3, lin_vel_world=z3, ang_vel_world=z3, gravity_body=z3,
                base_height=jnp.float32(0.3), joint_pos=z12, joint_vel=z12, last_joint_vel=z12, torque=z12,
                action=jnp.zeros(14), last_action=jnp.zeros(14), target=z12, target_unclipped=z12,
                soft_limits=jnp.zeros((12, 2)), kp_raw=z12, kp_range=jnp.array([20.0, 60.0]),
                kp_limit_scale=jnp.float32(1.0), default_joint_pos=z12, foot_pos=jnp.zeros((4, 3)),
                foot_floor_dist=jnp.zeros(4), foot_vel=jnp.zeros((4, 3)), foot_contact=jnp.zeros(4),
                first_contact=jnp.zeros(4), air_time=jnp.zeros(4), com=z3, collision_dist=jnp.ones(11),
                terminated=jnp.float32(0), dt=0.02)
    return rewards.RewardInputs(**{**base, **changes})


def test_the_shared_draw_ties_friction_gravity_and_payload_to_one_number():
    nominal = {"friction": 1.0, "gravity_z": -9.81, "trunk_mass": 6.9, "hip_mass": np.ones(4, np.float32)}
    cfg = randomization.DomainRandConfig(shared_draw=True)
    us = []
    for i in range(5):
        p = randomization.sample_model_params(jax.random.PRNGKey(i), cfg, nominal)
        u = [(float(p["friction"]) - 0.3) / 0.95, (float(p["gravity_z"]) + 9.81 + 1) / 2,
             (float(p["trunk_mass"]) - 6.9 + 1) / 4]
        assert max(u) - min(u) < 1e-5, u
        us.append(u[0])
    assert np.ptp(us) > 0.1  # one number per env, not one for all
    p = randomization.sample_model_params(jax.random.PRNGKey(0), randomization.DomainRandConfig(), nominal)
    assert abs((float(p["friction"]) - 0.3) / 0.95 - (float(p["gravity_z"]) + 10.81) / 2) > 1e-3


@pytest.fixture(scope="module")
def run_env():
    return make_env("P20", EnvConfig(domain_rand=randomization.DomainRandConfig(draw="run")))


def test_a_run_draw_keeps_the_model_through_resets_and_redraws_gains_at_a_full_reset(run_env):
    env = run_env
    assert env.draws_per_run and not make_env("P20").draws_per_run
    first = env.reset(jax.random.PRNGKey(0))
    full = env.reset(jax.random.PRNGKey(1), run_draws=first.info["dr"])
    for k in randomization.MODEL_PARAMS:
        np.testing.assert_array_equal(full.info["dr"][k], first.info["dr"][k])
    assert float(full.info["dr"]["kp_factor"]) != float(first.info["dr"]["kp_factor"])
    # the critic sees the kept model: its friction entry is the kept friction
    assert float(full.obs["privileged_state"][jnp.argmin(jnp.abs(full.obs["privileged_state"]
                                                                  - full.info["dr"]["friction"]))]) == \
        pytest.approx(float(first.info["dr"]["friction"]))
    # an auto-reset keeps all of it; with per-episode draws it draws anew
    info, _ = env._auto_reset(full.info, full.pipeline_state, jnp.bool_(True), jax.random.PRNGKey(2))
    for k, v in full.info["dr"].items():
        np.testing.assert_array_equal(info["dr"][k], v)
    ep = make_env("P20")
    s = ep.reset(jax.random.PRNGKey(0))
    info, _ = ep._auto_reset(s.info, s.pipeline_state, jnp.bool_(True), jax.random.PRNGKey(2))
    assert float(info["dr"]["friction"]) != float(s.info["dr"]["friction"])
    assert float(ep.reset(jax.random.PRNGKey(1), run_draws=s.info["dr"]).info["dr"]["friction"]) != \
        float(s.info["dr"]["friction"])  # run_draws means nothing to an env that draws per episode


def test_a_stale_critic_sees_the_last_full_reset_and_nothing_since():
    from tests.test_ppo import ReachEnv

    env = ReachEnv()
    results = {}
    for mode in ("current", "stale"):
        cfg = TrainConfig(num_envs=8, unroll_length=5, num_minibatches=2, hidden=8, n_blocks=1, critic_input=mode)
        tx = make_optimizer(cfg)
        it = jax.jit(make_iteration(env, cfg, tx))
        from vs_paper import ppo

        params = ppo.init_params(jax.random.PRNGKey(0), 2, 2, 1, 8, 1, 0.5)
        state = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), 8))
        ep = start_carry(state, cfg)
        assert len(ep) == (3 if mode == "stale" else 2)
        moved = state.replace(obs={**state.obs, "privileged_state": state.obs["privileged_state"] + 5.0})
        out = [it(params, tx.init(params), jnp.float32(1e-3), s, ep, jax.random.PRNGKey(2))[0] for s in (state, moved)]
        results[mode] = [np.asarray(o["critic"]["out"]["w"]) for o in out]
    np.testing.assert_array_equal(*results["stale"])  # the moved critic input was never read
    assert not np.array_equal(*results["current"])


def test_the_cli_preset_is_the_bottom_layer(monkeypatch):
    seen = {}

    def fake(policies, env_cfg, cfg, *a, **k):
        seen.update(env=env_cfg, train=cfg, policy=k["policy"])
        return {}

    monkeypatch.setattr(cli, "train_many", fake)
    cli.main(["--policies", "PLS", "--preset", "authors_code", "--minibatches", "8",
                "--set", "reward_weights.action_rate=-0.005"])
    e, t = seen["env"], seen["train"]
    assert (t.num_minibatches, t.init_std, t.critic_input) == (8, 1.0, "stale")  # the flag wins over the preset
    assert e.reward_weights["action_rate"] == -0.005 and e.reward_weights["feet_air_time"] == 0.5
    assert not seen["policy"].saturate_kp and e.domain_rand.draw == "run"
    cli.main(["--policies", "PLS"])
    assert presets.matching(seen["env"], seen["train"], seen["policy"]) == ["ours"]
    with pytest.raises(SystemExit):
        cli.main(["--policies", "PLS", "--preset", "paper"])


def test_the_experiment_is_one_job_of_two_programs_and_a_stop_starts_no_more(tmp_path, monkeypatch):
    started = {}
    monkeypatch.setattr(jobs, "start_programs", lambda run, programs, commit, budget: started.update(
        run=run, programs=programs, commit=commit, budget=budget) or {"pid": 0, "programs": programs})
    src = tmp_path / "training" / "authors_code" / "P20" / "seed0"
    src.mkdir(parents=True)
    (src / "params.npz").write_bytes(b"x")
    jobs.experiment(tmp_path / "run", "abc", iterations=510, budget_s=900, source=tmp_path / "training")
    progs = started["programs"]
    assert [p["name"] for p in progs] == ["authors_code", "ours_100M"] and started["budget"] == 900
    line = [" ".join(p["train_args"]) for p in progs]
    assert line[0].startswith("--preset authors_code --policies PLS P20 IJS --seeds 0 --iterations 510")
    assert line[1].startswith("--preset ours --policies PLS --seeds 0") and all("--resume" in x for x in line)
    assert (tmp_path / "run/policies/authors_code/P20/seed0/params.npz").read_bytes() == b"x"  # continued
    assert 510 * 4096 * 48 >= 100e6
    monkeypatch.undo()
    # the driver, on programs that end at once: each runs in turn, the first failure is the job's status
    run = tmp_path / "drive"
    run.mkdir()
    (run / "job.json").write_text(json.dumps({"programs": [
        {"name": "one", "train_args": ["--help"]}, {"name": "two", "train_args": ["--policies", "NOPE"]},
        {"name": "three", "train_args": ["--help"]}], "budget_s": None, "pid": 0, "commit": "x"}))
    r = subprocess.run([sys.executable, "-m", "vs_paper.jobs", "drive", str(run)], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert r.returncode == 2, r.stdout + r.stderr
    assert [ln for ln in r.stdout.splitlines() if ln.startswith("== ") and "exit" in ln] == \
        ["== one: exit 0", "== two: exit 2", "== three: exit 0"]
    job = json.loads((run / "job.json").read_text())
    (run / "job.json").write_text(json.dumps({**job, "budget_s": 10}))
    r = subprocess.run([sys.executable, "-m", "vs_paper.jobs", "drive", str(run)], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert r.returncode == 0 and r.stdout.count("not started (no time left)") == 3


def _row(mode: str, tracking, cot, push, walks=True) -> dict:
    """A row as scripts/stiffness_table.py's measure() writes one (its own test runs the real protocols)."""
    from vs_paper import paper

    bins = {f"<{b}": (push[(200, 250, 300).index(b)] if b in (200, 250, 300) else 100.0) for b in paper.FORCE_BINS}
    return {"folder": mode, "policy": mode, "mode": mode, "seed": 0, "arm": "x", "commit": "abc",
            "env_steps": 100_270_080, "iterations": 510, "engine": "c", "saturate_kp": True, "kp_limit_units": "p_gain",
            "stiffness_std": [0.5], "target_std_mean": 0.3, "kp_groups": {"0.5": [30.0], "1.0": [31.0]},
            "tracking": [{"speed_mps": v, "tracking_error": e, "cot": c, "n_runs": 8, "falls": 0}
                         for v, e, c in zip((0.5, 0.8, 1.0), tracking, cot)],
            "cot": dict(zip(("0.5", "0.8", "1"), cot)),
            "push": {k: {"paper": paper.PUSH_SUCCESS[mode][paper.FORCE_BINS.index(int(k[1:]))], "ours": v,
                         "n_trials": 8, "n_success": round(v * 0.08), "ci_low": 0.0, "ci_high": 100.0}
                     for k, v in bins.items()},
            "push_trials": 8, "walking_check": {"passes": walks, "vx_mean": 0.48, "fell": False}, "eval_s": 1.0}


def test_the_experiment_table_applies_its_rule_and_writes_table_figure_and_doc(tmp_path, monkeypatch):
    """scripts/authors_code_table.py's main path, with the protocols faked (scripts/stiffness_table.py's own
    test runs them): the rule counts strictly closer cells, needs the preset's policies to walk, and the
    outputs are written."""
    from conftest import load_module

    from vs_paper import paper

    mod = load_module(ROOT / "scripts" / "authors_code_table.py")
    root = tmp_path / "training"
    for arm, mode in (("authors_code", "PLS"), ("authors_code", "P20"), ("authors_code", "IJS"), ("ours_100M", "PLS")):
        d = root / arm / mode / "seed0"
        d.mkdir(parents=True)
        (d / "params.npz").write_bytes(b"x")
        (d / "meta.json").write_text(json.dumps({"commit": "abc", "device": "cpu", "mode": mode, "iterations": 2,
                                                 "env_steps": 2_000_000, "seed": 0, "obs_size": 52,
                                                 "privileged_size": 63, "action_size": 16}))
        (d / "metrics.csv").write_text("env_steps,vel_error,episode_length,std\n1e6,0.5,100,0.9\n2e6,0.4,200,0.8\n")
    near = {m: _row(m, paper.TRACKING_ERROR[m], paper.COT[m],
                    [paper.PUSH_SUCCESS[m][paper.FORCE_BINS.index(b)] for b in (200, 250, 300)]) for m in paper.COT}
    far = {m: _row(m, [t["tracking_error"] + 0.1 for t in r["tracking"]], [x * 0.7 for x in r["cot"].values()],
                   [r["push"][f"<{b}"]["ours"] - 10 for b in (200, 250, 300)]) for m, r in near.items()}
    measured = {}

    def fake(f, trials):
        mode = json.loads((f / "meta.json").read_text())["mode"]
        return measured.setdefault(str(f), (near if "training/authors_code" in str(f) else far)[mode])

    monkeypatch.setattr(mod.stiffness_table, "measure", fake)
    doc = tmp_path / "doc.md"
    doc.write_text("# x\n\n## Results\n\n**Not run yet.**\n")
    assert mod.main(["--trials", "8", "--root", str(root), "--doc", str(doc)]) == 0
    out = json.loads((root / "authors_code" / "table.json").read_text())
    assert out["decision"]["winner"] == "authors_code" and len(out["decision"]["cells"]) == 15
    assert "closer to the paper on 15 of 15 cells" in out["decision"]["why"]
    assert (root / "authors_code" / "curves.png").is_file() and len(measured) == 7  # P20: ours over seeds 1, 2
    text = doc.read_text()
    assert text.count(mod.MARKERS[0]) == 1 and "**Decision: authors_code.**" in text
    # the tolerance counts are per preset, not one count over both presets' policies
    lines = text.splitlines()
    assert any(x.startswith("| authors_code | IJS P20 PLS |") for x in lines), text
    assert any(x.startswith("| ours | ") for x in lines) and not any(x.startswith("| control |") for x in lines)
    # a preset policy that does not walk loses, however close its cells; ties go to neither
    preset = {m: dict(near[m]) for m in mod.MODES}
    preset["IJS"] = {**near["IJS"], "walking_check": {"passes": False, "vx_mean": 0.1, "fell": True}}
    d = mod.decide(preset, {m: far[m] for m in mod.MODES})
    assert d["winner"] == "ours" and "fail the walking check: IJS" in d["why"]
    d = mod.decide({m: near[m] for m in mod.MODES}, {m: near[m] for m in mod.MODES})
    assert d["winner"] == "ours" and {c["to"] for c in d["cells"]} == {"tie"}
    # not trained yet: a clear error naming the folder
    with pytest.raises(SystemExit):
        mod.main(["--root", str(tmp_path / "none"), "--doc", str(doc)])


def test_the_logged_std_is_over_the_policys_own_action_dims():
    """A program of several modes pads every policy's actions to the largest mode's; the padded dims keep
    their initial std, so the metric must leave them out (P20 in a program with IJS: 12 of 24 dims)."""
    from vs_paper.training.iteration import _mean_std

    std, mask = jnp.array([0.2, -0.4, 1.0, 1.0]), jnp.array([1.0, 1.0, 0.0, 0.0])
    assert float(_mean_std(std, mask)) == pytest.approx(0.3) and float(_mean_std(std)) == pytest.approx(0.65)
