# Device call: train several policies side by side on one GPU (each its own process, sharing the card),
# resuming from data/policies when they exist there. Env: BUDGET [s] per policy, MODES, SEED.
source scripts/gpu_prelude.sh
BUDGET=${BUDGET:-450}; SEED=${SEED:-0}
MODES=${MODES:-"P20 P50 PJS PLS IJS HJLS PLS_blind"}  # run several at once: they share the card
n=$(echo $MODES | wc -w)
export XLA_PYTHON_CLIENT_MEM_FRACTION=$(python3 -c "print(round(0.9/$n, 3))")
for m in $MODES; do
  base=${m%_blind}; extra=""; [ "$m" != "$base" ] && extra="--blind"
  dir=data/policies/$m/seed$SEED
  res=""; [ -f $dir/params.npz ] && res="--resume"
  python3 -m vs_paper.train --mode $base $extra --seed $SEED --out $dir $res \
    --time-budget $BUDGET > log_$m.txt 2>&1 &
done
wait
for m in $MODES; do echo "== $m"; tail -c 400 log_$m.txt | tr '\r' '\n' | tail -2; done
tar czf $OUT/policies.tgz --exclude=checkpoints data/policies log_*.txt
ls -la $OUT
