"""Training presets: named sets of config overrides, the one definition that the training CLI (``--preset``),
the Python API (:func:`configs`), the job runner (:mod:`vs_paper.jobs`) and the report read.

* ``ours``: the project's defaults (the paper's text where paper and authors' code disagree, plus our own
  departures; docs/model.md §12);
* ``authors_code``: every value where the authors' code, as it ran for the paper, differs from our default
  and that a config field can express (docs/model.md §12, column "authors_code");
* ``driven``: ours, with commands that include standing and slow walking, for the policies a robot or a
  visitor of the page drives (docs/model.md §12 #40); the paper's policies keep the authors' distribution.

A preset is a flat ``{field: value}`` dict as :func:`vs_paper.run_config.configs_from` takes it, so that
``--set`` and a notebook's parameters layer on top of it. Imports nothing heavy.
"""
from __future__ import annotations

from typing import Any, Mapping

#: Sources: the authors' training code (github.com/DarioRepoRuler/varstif_locomotion at 713b1ff, as it ran
#: for the paper's models), as file:line. UE = envs/robots/unitree_env.py, TW = envs/common/wrapper/
#: training_wrapper.py, MJ = envs/common/mjx_env.py, TB = tasks/PPOTaskBase.py, AC = model/actor_critic.py,
#: TR = config/train.yaml, PY = config/policy/ppo.yaml.
PRESETS: dict[str, dict[str, Any]] = {
    "ours": {},
    "authors_code": {
        # rewards (§12 #4-#8): their weights (TR:90-110) and gates
        "reward_weights.action_rate": -0.002,  # TR:90-110, term UE:940-941
        "reward_weights.feet_air_time": 0.5,  # TR:90-110, term UE:953-962
        "reward_weights.power_distribution": -5e-6,  # TR:90-110, term UE:999-1005
        "reward_weights.foot_clearance": 0.0,  # not in reward_scales (TR:90-110); computed, unused (UE:975-982)
        "reward_params.move_gate": 0.05,  # any |cmd_i| > 0.05: air-time reward and clock (UE:628-635, 953-962)
        "reward_params.move_gate_rule": "any",
        "reward_params.com_squared": False,  # L2 norm, not squared (UE:1017-1020)
        # commands every 10 s (§12 #3: TR:11, UE:721-725); no time-out (§12 #14): their step counter wraps
        # without a reset (UE:693-737), so an episode ends in a fall or at the full reset of all envs every
        # 50 iterations (2400 steps, TB:252, 291-294)
        "command_interval": 500,
        "episode_length": 1_000_000,
        # randomization (§12 #15, #18, #19, #38)
        "domain_rand.gain_factors_fixed_only": True,  # Kp/Kd factors in P modes only (UE:216-221, 268-270)
        "domain_rand.delay_substeps_min": 1,  # randint(1, 3) substeps = 5 or 10 ms (UE:607-608, MJ:68-80)
        "domain_rand.delay_substeps_max": 2,
        "domain_rand.draw": "run",  # model once per env (TW:120-189), gains per full reset (UE:216-221)
        "domain_rand.shared_draw": True,  # friction, gravity, payload from one key (TW:143-158)
        # Kp unclipped, its excess charged in N·m/rad (§12 #35, #39: UE:922-933, 667; NaN path TW:224-266)
        "saturate_kp": False,
        "reward_params.kp_limit_units": "nm_per_rad",
        # PPO (§12 #23, #33)
        "init_std": 1.0,  # PY:6
        "num_minibatches": 4,  # PY:29-43
        "actor_out_scale": 1.0,  # PyTorch's default init, no scaled last layer (AC:57-78)
        "critic_input": "stale",  # the critic reads the observation of the last full reset (TB:152, 171)
    },
    # §12 #40: a tenth of the commands (0, 0, 0), as MuJoCo Playground's Go1 joystick draws them, and the
    # planar part of a command slower than 0.2 m/s zeroed, as legged_gym does: drawn uniformly from [-1, 1]^3
    # a command is never still and only 3 % of them are that slow, and the paper's policies fall there
    "driven": {
        "command_zero_share": 0.1,
        "command_zero_below": 0.2,
    },
}

#: the preset a run gets when it names none
DEFAULT = "ours"


def overrides(name: str) -> dict[str, Any]:
    """The preset's ``{field: value}`` overrides; a ValueError naming the valid presets for another name."""
    if name not in PRESETS:
        raise ValueError(f"preset {name!r}: valid presets are {', '.join(PRESETS)} (docs/model.md §12)")
    return dict(PRESETS[name])


def configs(name: str = DEFAULT, *more: Mapping[str, Any] | None):
    """``(EnvConfig, TrainConfig, PolicySettings)`` of the preset (:class:`vs_paper.run_config.Configs`; the
    last: the defaults of each policy's own settings, no mode), with ``more`` override layers on top (as
    :func:`vs_paper.run_config.configs_from` takes them), e.g. ``configs("authors_code", {"seed": 1})``;
    hand them to :func:`vs_paper.training.trainer.train_many` (``policy=``) or, with a mode,
    :func:`vs_paper.training.trainer.train`."""
    from vs_paper.run_config import configs_from

    return configs_from(overrides(name), *more)


def matching(env_config, train_config, settings) -> list[str]:
    """The presets whose every override holds in these configs and policy settings and whose every field
    that another preset sets and it does not is at our default (so ``ours`` only where no other preset's
    field differs from it), e.g. to label a policy from its saved configs and settings."""
    from vs_paper.run_config import override_values

    given = override_values(env_config, train_config, settings)
    fields = {k for p in PRESETS.values() for k in p}  # what some preset sets: elsewhere a run is its own
    want = {name: override_values(*configs(name)) for name in PRESETS}
    return [name for name in PRESETS if all(given[k] == want[name][k] for k in fields)]
