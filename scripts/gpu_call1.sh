# Device call 1: env throughput table, then the paper PPO settings (A) and ours (B) for PLS side by side.
source scripts/gpu_prelude.sh
python3 benchmarks/env_throughput.py --num-envs 4096 8192 --modes PLS P20 --steps 100 2>&1 | grep -v warp | tee $OUT/bench_env.txt
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.4
python3 -m vs_paper.train --mode PLS --out runs/A --minibatches 4 --init-std 1.0 --time-budget ${BUDGET:-200} > runs_A.log 2>&1 &
python3 -m vs_paper.train --mode PLS --out runs/B --time-budget ${BUDGET:-200} > runs_B.log 2>&1 &
wait
tail -c 3000 runs_A.log; tail -c 3000 runs_B.log
cp runs_A.log runs_B.log $OUT/
rm -rf runs/*/checkpoints/ckpt_0000[0-9][0-9].npz.tmp
tar czf $OUT/runs.tgz runs
