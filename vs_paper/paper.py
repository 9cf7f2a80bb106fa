"""The paper's own numbers, in one place, transcribed from P Fig. "combined_speed_tracking", Table
"force_push_comparison" and Fig. "cot" (the experiments are described in docs/model.md §1). Every table
in figures/ puts ours next to these."""

#: the paper's six stiffness modes: every list of modes (notebooks, pipeline, report, plots, Makefile, the GPU
#: jobs and scripts/gpu.sh) is this one
MODES = ("P20", "P50", "PJS", "PLS", "IJS", "HJLS")
VARIABLE_MODES = ("PJS", "PLS", "IJS", "HJLS")
#: the policies we train: the six modes and the blind PLS for hardware (docs/model.md §11). A policy's
#: folder name; its mode and blindness are in its env_config.json / meta.json (policies.policy_spec parses names)
POLICIES = MODES + ("PLS_blind",)
#: the fixed-stiffness modes: the push figure draws their recovery boundary in every other mode's panel
FIXED_MODES = tuple(m for m in MODES if m not in VARIABLE_MODES)
#: each policy's colour in every figure (vs_paper.plots.color; a grouping of one's own gets one by its name)
COLORS = dict(zip(POLICIES, ("#7f7f7f", "#2b2b2b", "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff9896")))
#: the modes of the stiffness-during-a-push figure, in its (the paper's Fig. "push_test_stiff") order
STIFFNESS_TRACE_MODES = ("P20", "P50", "PLS", "PJS", "IJS", "HJLS")
SPEEDS = (0.5, 0.8, 1.0)  # [m/s]

#: mean absolute velocity tracking error [m/s] by mode and speed (docs/model.md §1.1)
TRACKING_ERROR = {
    "IJS": (0.0411, 0.04704, 0.0505),
    "PJS": (0.0158, 0.01966, 0.0294),
    "PLS": (0.0132, 0.01448, 0.0191),
    "HJLS": (0.0232, 0.038254, 0.0582),
    "P20": (0.049, 0.0833, 0.0834),
    "P50": (0.0215, 0.02509, 0.0253),
}

FORCE_BINS = (100, 150, 200, 250, 300)  # [N], cumulative "< F"
#: push-recovery success rate [%] over pushes below each force (docs/model.md §1.2)
PUSH_SUCCESS = {
    "IJS": (100.00, 98.73, 96.06, 93.53, 90.44),
    "PJS": (100.00, 100.00, 96.63, 89.34, 81.64),
    "PLS": (100.00, 99.66, 97.66, 92.34, 85.65),
    "HJLS": (99.83, 99.32, 97.03, 91.58, 83.93),
    "P20": (99.48, 99.07, 94.98, 89.93, 83.08),
    "P50": (100.00, 99.75, 97.20, 89.93, 81.77),
}

#: cost of transport (dimensionless) by mode and speed (docs/model.md §1.5)
COT = {
    "PJS": (0.6342, 0.6971, 0.7334),
    "PLS": (0.654, 0.6885, 0.7168),
    "IJS": (0.7972, 0.7952, 0.807),
    "HJLS": (0.5944, 0.6627, 0.709),
    "P20": (0.5988, 0.6433, 0.6914),
    "P50": (0.7116, 0.7508, 0.7722),
}

#: the paper's claims that figures/vs_paper.md checks against our numbers
CLAIMS = {
    "pls_tracks_best": "PLS has the lowest tracking error among the variable-stiffness modes at every speed",
    "vic_beats_p20_push": "every variable-stiffness mode beats P20 on push success at < 200, < 250 and < 300 N",
    "ijs_most_robust": "IJS has the highest push success at < 250 N and < 300 N",
    "hjls_lowest_cot": "HJLS has the lowest cost of transport among the variable-stiffness modes at every speed",
    "payload_raises_stiffness": "a 5 kg payload raises the commanded stiffness of the variable-stiffness policies",
}
