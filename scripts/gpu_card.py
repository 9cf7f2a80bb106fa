"""What ``scripts/gpu.sh bench | profile | paper`` (and ``start``'s env timing) run on the borrowed GPU card:
the benchmarks and ``make paper``, each table to the call's ``$OUT`` (docs/gpu.md). Settings from the env:

* bench: BENCH_IT, WALK_IT, WALK_VARIANTS ("unroll_length=24; num_minibatches=8": one walking row per lever,
  beside the baseline), BENCH_SET (overrides for every row), PEER_STEPS, T_BENCH [s], DETACH=1 (run it
  detached, longer than a call: ``gpu.sh collect`` brings back its table);
* profile: ENVS, T_PROFILE, T_ENV [s], PROFILE_POLICY; paper: COMMIT (needed), T_PAPER [s], DETACH=1 (then
  ``paper_collect``, WAIT [s]); env_timing: BENCH_S [s].

RUN (the run folder), SITE (where the carried wheels go) and OUT come from gpu.sh and the device call.
"""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import tarfile
import time
from pathlib import Path

ENV = os.environ
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # vs_paper, run as a script from any folder
RUN, SITE = Path(ENV.get("RUN", "/root/vs_run")), Path(ENV.get("SITE", "/root/vs_site"))
PY = sys.executable
ENV_BENCH = ["benchmarks/env_throughput.py", "--num-envs", "4096", "--modes", "PLS", "--tasks", "7", "--steps", "40"]


def _tail(path: Path, n: int) -> None:
    """The last ``n`` lines of ``path``, without MuJoCo Warp's import notices."""
    lines = [line for line in path.read_text(errors="replace").splitlines() if "warp" not in line.lower()]
    print("\n".join(lines[-n:]))


def _install(wheels: str, stamp: str) -> None:
    """The carried ``wheels`` folder's wheels into SITE, once (``SITE/stamp`` marks it done)."""
    if not (SITE / stamp).is_file():
        subprocess.run([PY, "-m", "pip", "install", "-q", "--no-index", "--no-deps", "--no-compile", "--no-cache-dir",
                        "--target", str(SITE), *map(str, sorted(Path(wheels).glob("*.whl")))], check=True)
        (SITE / stamp).touch()


def _timed(seconds: str, cmd: list[str], log: Path, **env) -> int:
    """``cmd`` under ``timeout seconds``, its output into ``log``; its exit status."""
    with open(log, "wb") as f:
        return subprocess.run(["timeout", seconds, *cmd], stdout=f, stderr=subprocess.STDOUT,
                              env={**ENV, **env}).returncode


def _alive(pid_file: Path) -> bool:
    try:
        os.kill(int(pid_file.read_text()), 0)
    except (OSError, ValueError):
        return False
    return True


def bench(out: Path) -> int:
    """benchmarks/train_throughput.py, with MuJoCo Playground's Go1 peer where .whl_peer/ is carried."""
    peer = []
    if Path(".whl_peer/menagerie_go1.tar.xz").is_file():
        _install(".whl_peer", ".peer_installed")
        (RUN / "menagerie").mkdir(parents=True, exist_ok=True)
        with tarfile.open(".whl_peer/menagerie_go1.tar.xz") as tar:
            tar.extractall(RUN / "menagerie", filter="data")
        peer = ["--peer-menagerie", str(RUN / "menagerie")]
    else:
        print("no .whl_peer/menagerie_go1.tar.xz (carry .whl_peer, made by PEER=1 scripts/gpu_wheels.sh): "
              "the Playground peer is left out")
    variants = [x for v in ENV.get("WALK_VARIANTS", "").split(";") if v.strip() for x in ("--walk-variant", v)]
    cmd = [PY, "benchmarks/train_throughput.py", "--iterations", ENV.get("BENCH_IT", "20"), "--walk-iterations",
           ENV.get("WALK_IT", "0"), "--peer-timesteps", ENV.get("PEER_STEPS", "30000000"), *peer,
           *shlex.split(ENV.get("BENCH_SET", "")), *variants]
    no_prealloc = {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"}  # the peer runs in a second process on the same card
    if ENV.get("DETACH", "0") != "1":
        print(f"exit {_timed(ENV.get('T_BENCH', '540'), cmd, out / 'train_throughput.txt', **no_prealloc)}")
        _tail(out / "train_throughput.txt", 25)
        return 0
    from vs_paper import jobs

    if jobs.running(RUN) or _alive(RUN / "bench.pid"):
        print("a job or bench is running already: stop it first")
        return 1
    RUN.mkdir(parents=True, exist_ok=True)
    with open(RUN / "train_throughput.txt", "wb") as log:
        p = subprocess.Popen(["timeout", ENV.get("T_BENCH", "1500"), *cmd], stdout=log, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, env={**ENV, **no_prealloc}, start_new_session=True)
    (RUN / "bench.pid").write_text(f"{p.pid}\n")
    print(f"bench pid {p.pid} detached: bring its table back with collect")
    time.sleep(float(ENV.get("WAIT", "20")))
    _tail(RUN / "train_throughput.txt", 8)
    return 0


def profile(out: Path) -> int:
    """benchmarks/env_profile.py (mjx.step variants, the env beside the physics), then env_throughput.py; each
    table is printed as soon as it is measured, so a time limit keeps the ones before it."""
    go2 = []
    if Path(".whl_go2/unitree_go2/scene_mjx.xml").is_file():
        go2 = ["--menagerie-go2", ".whl_go2/unitree_go2"]
    else:
        print("no .whl_go2/unitree_go2/ (carry .whl_go2, made by MENAGERIE_GO2=<folder> scripts/gpu_wheels.sh): "
              "menagerie's rows are left out")
    policy = ["--policy", ENV["PROFILE_POLICY"]] if ENV.get("PROFILE_POLICY") else []
    cmd = [PY, "benchmarks/env_profile.py", "--num-envs", ENV.get("ENVS", "4096"), *go2, *policy]
    print(f"exit {_timed(ENV.get('T_PROFILE', '200'), cmd, out / 'env_profile.txt')}")
    _tail(out / "env_profile.txt", 60)
    print(f"exit {_timed(ENV.get('T_ENV', '80'), [PY, *ENV_BENCH], out / 'env_throughput.txt')}")
    _tail(out / "env_throughput.txt", 10)
    return 0


def _paper_ready() -> bool:
    """The notebook stack installed (from a carried .whl_paper) and the policies shipped; says what is missing."""
    if Path(".whl_paper").is_dir():
        _install(".whl_paper", ".paper_installed")
    if not (SITE / ".paper_installed").is_file():
        print("no notebook stack here: carry .whl_paper (PAPER=1 scripts/gpu_wheels.sh), in this call or an "
              "earlier one", file=sys.stderr)
        return False
    packed = Path(".whl_policies/policies.tar.gz")
    if not _has_policies() and packed.is_file():
        with tarfile.open(packed) as tar:
            tar.extractall(".", members=[m for m in tar if m.name.startswith("data/policies/")], filter="data")
        print(f"data/policies unpacked from {packed} (committed at {_packed_commit()})")
    if not _has_policies():
        print("no data/policies in this tree: carry .whl_policies (PAPER=1 scripts/gpu_wheels.sh) or ship it "
              "(device_slim.sh on data/policies)", file=sys.stderr)
        return False
    return True


def _has_policies() -> bool:
    return any(Path("data/policies").glob("*/seed*/params.npz"))


def _packed_commit() -> str:
    f = Path(".whl_policies/COMMIT")
    return f.read_text().strip()[:7] if f.is_file() else "an unknown commit"


def _commit_env() -> dict[str, str]:
    """What provenance.git_commit reads in a tree without .git: COMMIT, shortened as tables show it."""
    from vs_paper import provenance

    return {"VS_PAPER_COMMIT": provenance.short_commit(ENV["COMMIT"])}


def _make_paper(tree: Path) -> list[str]:
    return ["make", "paper", f"PY={PY}", "STAMP=", "GPU_STAMP=", "GPU=1", f"PYTHONPATH={SITE}:{tree}"]


def _card() -> str:
    try:
        return " ".join(subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"], capture_output=True,
                                       text=True).stdout.splitlines()[:1])
    except FileNotFoundError:
        return "a machine without nvidia-smi"


def _pack_paper(tree: Path, log: Path, out: Path, line: str, since: float) -> None:
    """``line`` into OUT/paper_time.txt, the log, and the tree's tables and report into OUT, with
    ``paper_tables.txt`` naming each file changed since ``since`` (a time.time()) or not. Unchanged files
    are the shipped (CPU) ones: a notebook the run did not reach, or one whose numbers came out the same
    (write_table keeps those as they were). The log's "ran in" lines tell which is which."""
    print(line)
    (out / "paper_time.txt").write_text(line + "\n")
    if log.resolve() != (out / "paper.log").resolve():
        (out / "paper.log").write_bytes(log.read_bytes())
    text = log.read_bytes()[-3000:].decode(errors="replace").replace("\r", "\n")
    print("\n".join([x for x in text.splitlines() if x][-15:]))
    files = [f for f in [*sorted((tree / "figures" / "tables").glob("*")), tree / "figures" / "vs_paper.md"] if f.is_file()]
    changed = [f.stat().st_mtime >= since for f in files]
    with tarfile.open(out / "paper_tables.tgz", "w:gz") as tar:
        for f in files:
            tar.add(f, arcname=str(f.relative_to(tree)))
    (out / "paper_tables.txt").write_text("".join(f"{'changed by this run' if c else 'as shipped'}  {f.relative_to(tree)}\n"
                                                  for f, c in zip(files, changed)))
    print(f"paper_tables.tgz: {len(files)} files, {sum(changed)} changed by this run (paper_tables.txt)")


def paper(out: Path) -> int:
    """``make paper`` with the machine's python and jax (no .venv); GPU=1: the protocols run on MJX. DETACH=1:
    in a copy of the tree under RUN (the next call copies the working tree over this one), detached, bounded
    by T_PAPER (default 1500 s) instead of the call; ``gpu.sh paper-collect`` waits for it and packs it."""
    if not re.fullmatch(r"[0-9a-f]{7,40}", ENV.get("COMMIT", "")):
        # the copy has no .git: without it every table and figure would say "vs_paper unknown"
        print(f"gpu_card.py paper: set COMMIT to the commit this tree was made from (got {ENV.get('COMMIT', '')!r})",
              file=sys.stderr)
        return 2
    if not _paper_ready():
        return 1
    if ENV.get("DETACH", "0") == "1":
        return _paper_detached()
    t0 = time.time()
    rc = _timed(ENV.get("T_PAPER", "560"), _make_paper(Path.cwd()), out / "paper.log", **_commit_env())
    _pack_paper(Path.cwd(), out / "paper.log", out, f"make paper: exit {rc} after {time.time() - t0:.0f} s on {_card()}", t0)
    return 0


PAPER_TREE, PAPER_PID, PAPER_RC, PAPER_START = (RUN / n for n in ("paper_tree", "paper.pid", "paper.rc", "paper.start"))


def _paper_detached() -> int:
    if _alive(PAPER_PID):
        print(f"make paper is running already (pid {PAPER_PID.read_text().strip()}): paper-collect, or stop it")
        return 1
    shutil.rmtree(PAPER_TREE, ignore_errors=True)
    shutil.copytree(Path.cwd(), PAPER_TREE, ignore=shutil.ignore_patterns(".whl*", ".venv", ".git", "out"), symlinks=True)
    PAPER_RC.unlink(missing_ok=True)
    PAPER_START.write_text(f"{time.time()}\n")
    make = shlex.join(["timeout", ENV.get("T_PAPER", "1500"), *_make_paper(PAPER_TREE)])
    wrapper = f't0=$(date +%s); {make}; rc=$?; echo "$rc $(( $(date +%s) - t0 ))" > {shlex.quote(str(PAPER_RC))}'
    with open(RUN / "paper.log", "wb") as log:
        p = subprocess.Popen(["sh", "-c", wrapper], cwd=PAPER_TREE, stdout=log, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, env={**ENV, **_commit_env()}, start_new_session=True)
    PAPER_PID.write_text(f"{p.pid}\n")
    print(f"make paper pid {p.pid} detached in {PAPER_TREE}: bring it back with paper-collect")
    return 0


def paper_collect(out: Path) -> int:
    """Wait up to WAIT s (default 240) for the detached ``make paper``, then pack what it has written so far."""
    if not PAPER_PID.is_file():
        print("no detached make paper here (DETACH=1 gpu.sh paper starts one)", file=sys.stderr)
        return 1
    end = time.time() + float(ENV.get("WAIT", "240"))
    while time.time() < end and _alive(PAPER_PID):
        time.sleep(5)
    started = float(PAPER_START.read_text())
    if PAPER_RC.is_file():
        rc, secs = PAPER_RC.read_text().split()
        line = f"make paper: exit {rc} after {secs} s on {_card()}"
    else:
        line = f"make paper: still running after {time.time() - started:.0f} s on {_card()}"
    _pack_paper(PAPER_TREE, RUN / "paper.log", out, line, started)
    return 0


def env_timing(out: Path | None) -> int:
    """The env's steps/s while a job compiles (the GPU is idle then), into RUN/bench_env.txt (and $OUT)."""
    log = RUN / "bench_env.txt"
    _timed(ENV.get("BENCH_S", "150"), [PY, *ENV_BENCH], log)
    _tail(log, 8)
    if out is not None:
        (out / log.name).write_bytes(log.read_bytes())
    return 0


COMMANDS = {"bench": bench, "profile": profile, "paper": paper, "paper_collect": paper_collect,
            "env_timing": env_timing}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0] not in COMMANDS:
        print(f"usage: python scripts/gpu_card.py {{{','.join(COMMANDS)}}}", file=sys.stderr)
        return 2
    out = Path(ENV["OUT"]) if ENV.get("OUT") else None
    if out is None and argv[0] != "env_timing":
        print(f"gpu_card.py {argv[0]}: set OUT to the folder for its tables (the device call sets it)", file=sys.stderr)
        return 2
    return COMMANDS[argv[0]](out)


if __name__ == "__main__":
    raise SystemExit(main())
