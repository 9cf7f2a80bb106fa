#!/usr/bin/env bash
# Fill .whl/ with the Python 3.12 x86-64 wheels that a CUDA machine with jax preinstalled but no MuJoCo
# needs to run vs_paper's training (versions as in environment.lock). Run here, from the repo root; the
# GPU machine then installs them with `scripts/gpu.sh` (carry .whl). jax itself is not included: the GPU
# machine's own jax + CUDA plugin stay.
#
#   PEER=1 MENAGERIE=/path/to/mujoco_menagerie bash scripts/gpu_wheels.sh
# also fills .whl_peer/ with what the MuJoCo Playground peer benchmark needs (brax, playground and their
# pure-Python deps, lxml) and menagerie's unitree_go1/ packed as .whl_peer/menagerie_go1.tar.xz (Playground
# would otherwise git-clone the menagerie on the offline GPU machine). That is ≈ 16 MB in a folder of its
# own, so that a training call (carry .whl) does not ship it: carry it (".whl", ".whl_peer") only for
# `gpu.sh bench`, in a call without the committed policies (`scripts/device_slim.sh on data/policies`),
# or the 64 MiB a device call carries is exceeded.
#
#   PAPER=1 bash scripts/gpu_wheels.sh
# also fills .whl_paper/ with the notebook stack `make paper` needs beyond the GPU image's packages
# (papermill, jupytext, ipykernel and their dependencies at the lock's versions, ≈ 16 MB), for
# `gpu.sh paper`: carry ".whl", ".whl_paper" in one call (with data/policies slimmed out), then the
# policies in the next. It also packs data/policies as committed at HEAD into .whl_policies/policies.tar.gz
# (≈ 51 MB against 64 MB unpacked, which left the tree only just under a call's 64 MiB): the next call
# carries ".whl_policies" instead of shipping data/policies (docs/gpu.md, "make paper on a GPU").
#
#   MENAGERIE_GO2=/path/to/mujoco_menagerie/unitree_go2 bash scripts/gpu_wheels.sh
# also copies menagerie's Go2 scene_mjx.xml and go2_mjx.xml (BSD-3-Clause, ≈ 13 kB; the meshes are not
# needed: benchmarks/menagerie_go2.py deletes them before compiling) into .whl_go2/unitree_go2/, for
# `gpu.sh profile`'s menagerie rows: carry ".whl", ".whl_go2".
#
#   WARP=1 bash scripts/gpu_wheels.sh
# also downloads what MJX's Warp physics (EnvConfig.physics_impl="warp") needs beyond .whl/: warp-lang 1.18.0
# (MJX 3.17.0's `warp` extra pins it; MJX runs its own vendored copy of MuJoCo Warp, so the PyPI mujoco-warp
# wheel is not used; warp-lang needs only numpy), ≈ 149 MB, into .whl_warp/full/, and cuts it with
# `scripts/warp.sh split` into .whl_warp/p1/ ... (≤ PIECE = 36M = 36 MiB each, a sha256 MANIFEST in each):
# carry ".whl", ".whl_warp/pK" in one call per piece (docs/gpu.md, "MuJoCo Warp").
set -euo pipefail
cd "$(dirname "$0")/.."
exclude=$(git rev-parse --git-path info/exclude 2>/dev/null || echo .git/info/exclude)  # a worktree's too
for d in .whl .whl_peer .whl_go2 .whl_paper .whl_warp; do
  grep -qx "/$d/" "$exclude" 2>/dev/null || echo "/$d/" >> "$exclude"
done
if [ -n "${MENAGERIE_GO2:-}" ]; then
  for f in scene_mjx.xml go2_mjx.xml; do
    [ -f "$MENAGERIE_GO2/$f" ] || { echo "$MENAGERIE_GO2/$f not found (MENAGERIE_GO2 = menagerie's unitree_go2 folder)" >&2; exit 1; }
  done
  mkdir -p .whl_go2/unitree_go2
  cp "$MENAGERIE_GO2/scene_mjx.xml" "$MENAGERIE_GO2/go2_mjx.xml" .whl_go2/unitree_go2/
  [ -f "$MENAGERIE_GO2/LICENSE" ] && cp "$MENAGERIE_GO2/LICENSE" .whl_go2/unitree_go2/ || true
fi
pkgs=${WHEELS:-"mujoco==4.0.1 mujoco-core==4.0.1 mujoco-mjx==3.17.0 trimesh==5.2.4 glfw==2.11.1"}
peer=""
if [ "${PEER:-0}" = 1 ]; then
  : "${MENAGERIE:?PEER=1 needs MENAGERIE=<folder holding the menagerie unitree_go1/>}"
  [ -f "$MENAGERIE/unitree_go1/go1.xml" ] || { echo "$MENAGERIE/unitree_go1/go1.xml not found" >&2; exit 1; }
  peer=${PEER_WHEELS:-"brax==0.14.2 playground==0.2.0 ml_collections==1.1.0 jaxopt==0.8.5 tensorboardx==2.6.5 mediapy==1.2.7 lxml==6.2.1"}
fi
mkdir -p .whl
download() {  # folder, packages
  local dest=$1; shift
  for p in "$@"; do
    python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
      --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
      --platform manylinux2014_x86_64 -d "$dest" "$p"
  done
}
download .whl $pkgs
# peer wheels left in .whl/ by an earlier version of this script would travel with every training call
for p in brax playground ml_collections jaxopt tensorboardx mediapy lxml menagerie_go1; do
  for f in .whl/$p-* .whl/$p.*; do [ -e "$f" ] && mkdir -p .whl_peer && mv "$f" .whl_peer/; done
done
if [ "${PAPER:-0}" = 1 ]; then
  # what `pip install --dry-run papermill jupytext ipykernel` (Python 3.12, the lock's versions as constraints)
  # adds to the GPU image's packages (device KINDS list of 2026-11-17)
  paper=${PAPER_WHEELS:-"asttokens==3.0.2 comm==0.2.3 debugpy==1.8.22 entrypoints==0.4.2 executing==2.3.0
    fastjsonschema==2.22.3 ipykernel==7.4.0 ipython-pygments-lexers==1.2.0 ipython==9.19.1 jedi==0.20.2
    jsonschema-specifications==2025.9.1 jsonschema==4.26.0 jupyter-client==8.10.0 jupyter-core==5.9.1
    jupytext==1.19.7 matplotlib-inline==0.2.2 mdit-py-plugins==0.7.0 nbclient==0.11.0 nbformat==5.11.1
    nest-asyncio2==1.7.4 papermill==2.7.0 parso==0.8.8 pexpect==4.9.0 platformdirs==4.14.10
    prompt-toolkit==3.0.53 ptyprocess==0.7.0 pure-eval==0.2.4 pyzmq==27.3.0 referencing==0.37.0
    rpds-py==2026.9.1 stack-data==0.6.3 tenacity==9.2.1 tornado==6.6.2 traitlets==5.16.1 tzdata==2026.6
    wcwidth==0.9.6"}
  mkdir -p .whl_paper .whl_policies
  download .whl_paper $paper
  # what the tree's commit holds, not what the working tree has: the tables will name that commit
  git archive --format=tar HEAD data/policies | gzip -6 > .whl_policies/policies.tar.gz.tmp
  mv .whl_policies/policies.tar.gz.tmp .whl_policies/policies.tar.gz
  git rev-parse HEAD > .whl_policies/COMMIT
fi
if [ "${WARP:-0}" = 1 ]; then
  rm -rf .whl_warp/full && mkdir -p .whl_warp/full
  download .whl_warp/full ${WARP_WHEELS:-"warp-lang==1.18.0"}
  bash scripts/warp.sh split
fi
if [ -n "$peer" ]; then
  mkdir -p .whl_peer
  tar -cJf .whl_peer/menagerie_go1.tar.xz -C "$MENAGERIE" unitree_go1
  download .whl_peer $peer
fi
du -sh .whl .whl_peer .whl_go2 .whl_paper .whl_policies .whl_warp/p* 2>/dev/null || true
