"""Copy a finished run into data/policies/<NAME>/seed<N>/ (params, configs, metrics; no optimizer
checkpoints) and print the issue's walking check (8 s at 0.5 m/s forward, DR off) for it.

    python scripts/finalize_policy.py runs/cpuB data/policies/PLS/seed0
"""
import json
import shutil
import sys
from pathlib import Path

from vs_paper import evaluate
from vs_paper.train import load_policy

src, dst = Path(sys.argv[1]), Path(sys.argv[2])
dst.mkdir(parents=True, exist_ok=True)
for name in ("params.npz", "env_config.json", "train_config.json", "meta.json", "metrics.csv"):
    shutil.copy2(src / name, dst / name)
params, env_cfg, _, meta = load_policy(dst)
chk = evaluate.walking_check(meta["mode"], params, base_config=env_cfg)
chk["passes"] = chk["vel_error"] <= 0.05 and not chk["fell"]
(dst / "walking_check.json").write_text(json.dumps(chk, indent=2) + "\n")
print(json.dumps({"policy": str(dst), "env_steps": meta["env_steps"], "device": meta["device"], **chk}))
