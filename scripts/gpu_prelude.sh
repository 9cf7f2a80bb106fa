# Sourced at the start of every device-machine command: installs the carried .whl wheels
# (made by ../shared/gpu/wheels.sh + optax/etils/glfw/tqdm) next to the machine's own jax.
S=$(mktemp -d)
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target "$S" .whl/*.whl || exit 1
export PYTHONPATH="$S:$PWD" PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
python3 -c "import jax; print('jax', jax.__version__, jax.devices())"
