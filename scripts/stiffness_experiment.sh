#!/usr/bin/env bash
# The stiffness-limit experiment (docs/stiffness_experiment.md), as one detached job on the GPU machine:
# `bash scripts/gpu.sh experiment` starts it, `bash scripts/gpu.sh experiment-collect` brings back what it
# has written so far. Phases, each one train_many program on the one card, in this order (PHASES):
#
#   quick    resume the committed PLS and IJS seed-0 policies (data/policies/<mode>/seed0, shipped) under
#            arms A and B for QUICK_IT more iterations (254 = 50 M env steps), budget QUICK_S seconds
#   finish   P20 and P50 seeds 1-2 (data/policies, shipped) resumed to 1030 iterations: their Kp is fixed,
#            so the limit change does not touch them (FINISH_S)
#   scratch  PLS and IJS from scratch under control, A and B for SCRATCH_IT iterations (509 = 100 M env
#            steps), budget SCRATCH_S seconds
#
# Arms (defined in vs_paper/arms.py): control = today's defaults; A = the Kp excess charged in N·m/rad (the
# authors' scale); B = A plus the authors' unclipped Kp (Kp <= 0 terminates) and initial action std 1.0
# (init_std acts only from scratch: a resumed policy keeps its own std). Outputs under
# $RUN/<phase>/[<arm>/]<policy>/seed<N>/, logs in $RUN/<phase>.log. Needs COMMIT (the device copy has no .git) and the environment gpu.sh sets; EXTRA
# adds train flags to every phase (e.g. a tiny run on a CPU: EXTRA="--set num_envs=4 --set unroll_length=4";
# --set, not --num-envs: a resume refuses a flag that contradicts the saved config unless --set names it).
set -uo pipefail
: "${COMMIT:?set COMMIT to the commit this tree was made from}" "${RUN:?}"
arm() { python3 -m vs_paper.arms "$@" || exit 1; }  # an arm's --arm flags (vs_paper/arms.py)
ARM_A=$(arm A) && ARM_B=$(arm B) && ARM_B0=$(arm B --from-scratch) || exit 1
copy() {  # src_root dest_root policy seed
  mkdir -p "$2/$3" && rm -rf "$2/$3/seed$4" && cp -r "$1/$3/seed$4" "$2/$3/"
}
train() {  # phase, then vs_paper.train flags
  local ph=$1; shift
  echo "== $ph $(date -u +%FT%TZ): $*" >> "$RUN/phases.log"
  VS_PAPER_COMMIT=$COMMIT python3 -m vs_paper.train --out-root "$RUN/$ph" --checkpoint-every ${CKPT:-10} "$@" \
    ${EXTRA:-} > "$RUN/$ph.log" 2>&1 < /dev/null
  echo "== $ph exit $? $(date -u +%FT%TZ)" >> "$RUN/phases.log"
}
for ph in ${PHASES:-quick finish scratch}; do
  case $ph in
  quick)
    for arm in A B; do for n in PLS IJS; do copy data/policies "$RUN/quick/$arm" $n 0; done; done
    train quick --policies PLS IJS --seeds 0 --resume --iterations $((1030 + ${QUICK_IT:-254})) \
      --time-budget ${QUICK_S:-420} $ARM_A $ARM_B ;;
  finish)
    for n in P20 P50; do for s in 1 2; do copy data/policies "$RUN/finish" $n $s; done; done
    train finish --policies P20 P50 --seeds 1 2 --resume --iterations 1030 --time-budget ${FINISH_S:-240} ;;
  scratch)
    train scratch --policies PLS IJS --seeds 0 --iterations ${SCRATCH_IT:-509} --time-budget ${SCRATCH_S:-1500} \
      --arm control $ARM_A $ARM_B0 ;;
  *) echo "unknown phase $ph" >> "$RUN/phases.log" ;;
  esac
done
echo "== all phases done $(date -u +%FT%TZ)" >> "$RUN/phases.log"
