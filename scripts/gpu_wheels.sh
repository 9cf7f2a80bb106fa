#!/usr/bin/env bash
# Fill .whl/ with the Python 3.12 x86-64 wheels that a CUDA machine with jax preinstalled but no MuJoCo
# needs to run vs_paper's training (versions as in environment.lock). Run here, from the repo root; the
# GPU machine then installs them with `scripts/gpu.sh` (carry .whl). jax itself is not included: the GPU
# machine's own jax + CUDA plugin stay.
set -euo pipefail
cd "$(dirname "$0")/.."
grep -qx '/.whl/' .git/info/exclude 2>/dev/null || echo '/.whl/' >> .git/info/exclude
mkdir -p .whl
for p in ${WHEELS:-mujoco==4.0.1 mujoco-core==4.0.1 mujoco-mjx==3.17.0 trimesh==5.2.4 glfw==2.11.1}; do
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
    --platform manylinux2014_x86_64 -d .whl "$p"
done
du -sh .whl
