# Device call: env throughput table (run while the training process is still compiling on the CPU
# cores, so the GPU is idle for it), then PPO on one mode with a wall-clock budget.
source scripts/gpu_prelude.sh
BUDGET=${BUDGET:-180}; MODE=${MODE:-PLS}; SEED=${SEED:-0}
dir=data/policies/$MODE/seed$SEED; res=""; [ -f $dir/params.npz ] && res="--resume"
python3 benchmarks/env_throughput.py --num-envs 4096 8192 --modes PLS --steps 50 > $OUT/bench_env.txt 2>&1 &
python3 -m vs_paper.train --mode ${MODE%_blind} $([ "$MODE" != "${MODE%_blind}" ] && echo --blind) --seed $SEED \
  --out $dir $res --time-budget $BUDGET > $OUT/train_$MODE.log 2>&1
wait
grep -v warp $OUT/bench_env.txt; tail -c 600 $OUT/train_$MODE.log | tr '\r' '\n' | tail -3
tar czf $OUT/policies.tgz --exclude=checkpoints data/policies
