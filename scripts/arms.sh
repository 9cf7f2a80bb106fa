# The stiffness experiment's arms (docs/stiffness_experiment.md) as FIELD=VALUE overrides: the one
# definition that scripts/stiffness_experiment.sh (train's --arm NAME FIELD=VALUE ...) and
# `gpu.sh retrain` (a --set per override) both read. Sourced, not run. The control arm is today's defaults.
ARM_A="reward_params.kp_limit_units=nm_per_rad"  # the Kp excess charged in N·m/rad (the authors' scale)
ARM_B="$ARM_A clip_kp=false"                     # plus the authors' unclipped Kp (Kp <= 0 terminates)
B_FROM_SCRATCH="init_std=1.0"                    # B's initial action std: only from scratch (a resumed
                                                 # policy keeps its own std)
