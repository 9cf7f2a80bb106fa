"""The training experiments, as data: the stiffness experiment's arms, the continuation's jobs and the named
experiments. Plain values only; :mod:`vs_paper.jobs` (the generic detached-job runner) reads them in its
``continue`` and ``experiment`` subcommands, :mod:`vs_paper.arms` turns an arm into train flags. A new
experiment is an entry of :data:`EXPERIMENTS` (then ``python -m vs_paper.jobs experiment RUN --name NAME``).
"""
from __future__ import annotations

from typing import Any

from vs_paper.paper import POLICIES

# ---- the stiffness experiment's arms (docs/stiffness_experiment.md) ------------------------------------
#: each arm's config overrides (as vs_paper.run_config.configs_from takes them):
#: control: today's defaults (the Kp excess charged divided by p_gain; Kp saturated at its range);
#: A: the Kp excess charged in N·m/rad (the authors' scale); B: A plus the authors' unbounded Kp (Kp <= 0
#: terminates), from scratch also their initial action std 1.0
ARMS: dict[str, dict[str, Any]] = {
    "control": {},
    "A": {"reward_params.kp_limit_units": "nm_per_rad"},
    "B": {"reward_params.kp_limit_units": "nm_per_rad", "saturate_kp": False},
}
#: what an arm adds when it trains from scratch (a resumed policy keeps its own std)
FROM_SCRATCH: dict[str, dict[str, Any]] = {"B": {"init_std": 1.0}}

# ---- the continuation (docs/stiffness_experiment.md) ----------------------------------------------------
#: every committed policy of one seed resumed to CONTINUE_TO iterations in one program
CONTINUE_TO = 1284
#: job -> (seed, {arm: policies}); None: under the arm job 1 decided, every policy. Job 1: seed 0, every
#: policy under arm B and PLS, IJS under A too (the paired comparison); jobs 2 and 3: seeds 1 and 2
CONTINUATION = {1: (0, {"B": POLICIES, "A": ("PLS", "IJS")}), 2: (1, None), 3: (2, None)}
#: jobs that are not to run: job 1 (run 2026-12-23, data/training/cont) showed the Kp floor was not the main
#: cause of the CoT gap, so seeds 1-2 wait for the authors'-code experiment instead
SUPERSEDED = {2, 3}

# ---- the named experiments of ``jobs experiment --name`` -----------------------------------------------
#: name -> ({arm: (preset, policies)}, iterations): seed 0 from scratch, one training program per arm (one
#: program cannot step two presets), run one after the other in one job into ``policies/<arm>/<policy>/seed0``
EXPERIMENTS = {
    # the authors'-code experiment (docs/authors_code.md): 510 iterations = 100.3 M env steps each
    "authors_code": ({"authors_code": ("authors_code", ("PLS", "P20", "IJS")), "ours_100M": ("ours", ("PLS",))}, 510),
    # the retrain for the policies a robot or a visitor of the page drives (issue 45, docs/model.md §12 #40):
    # zero and slow commands (the driven preset), both in one program; 765 iterations = 150.4 M env steps each
    "driven": ({"driven": ("driven", ("PLS", "PLS_blind"))}, 765),
}
