#!/usr/bin/env bash
# Fill .whl/ with the Python 3.12 x86-64 wheels that a CUDA machine with jax preinstalled but no MuJoCo
# needs to run vs_paper's training (versions as in environment.lock). Run here, from the repo root; the
# GPU machine then installs them with `scripts/gpu.sh` (carry .whl). jax itself is not included: the GPU
# machine's own jax + CUDA plugin stay.
#
#   PEER=1 MENAGERIE=/path/to/mujoco_menagerie bash scripts/gpu_wheels.sh
# adds what the MuJoCo Playground peer benchmark needs (brax, playground and their pure-Python deps, lxml)
# and packs menagerie's unitree_go1/ into .whl/menagerie_go1.tar.xz (Playground would otherwise git-clone
# the menagerie on the offline GPU machine). That is ≈ 16 MB more: ship it in a call without the
# committed policies (`scripts/device_slim.sh on`), the 64 MiB a device call carries is otherwise exceeded.
set -euo pipefail
cd "$(dirname "$0")/.."
grep -qx '/.whl/' .git/info/exclude 2>/dev/null || echo '/.whl/' >> .git/info/exclude
mkdir -p .whl
pkgs=${WHEELS:-"mujoco==4.0.1 mujoco-core==4.0.1 mujoco-mjx==3.17.0 trimesh==5.2.4 glfw==2.11.1"}
if [ "${PEER:-0}" = 1 ]; then
  : "${MENAGERIE:?PEER=1 needs MENAGERIE=<folder holding the menagerie unitree_go1/>}"
  [ -f "$MENAGERIE/unitree_go1/go1.xml" ] || { echo "$MENAGERIE/unitree_go1/go1.xml not found" >&2; exit 1; }
  pkgs="$pkgs brax==0.14.2 playground==0.2.0 ml_collections==1.1.0 jaxopt==0.8.5 tensorboardx==2.6.5 mediapy==1.2.7 lxml==6.2.1"
  tar -cJf .whl/menagerie_go1.tar.xz -C "$MENAGERIE" unitree_go1
fi
for p in $pkgs; do
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
    --platform manylinux2014_x86_64 -d .whl "$p"
done
du -sh .whl
