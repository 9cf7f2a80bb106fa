"""Training as a detached job in a run folder, on any machine: a workstation's GPU, a cluster node, a
preemptible cloud instance. Nothing here assumes how the machine was obtained.

    python -m vs_paper.jobs start RUN [--commit SHA] -- --policies PLS IJS --seeds 0 --iterations 1030
    python -m vs_paper.jobs continue RUN --job 1 [--from data/policies]   # the continuation's jobs
    python -m vs_paper.jobs experiment RUN [--from data/training]          # the authors'-code experiment
    python -m vs_paper.jobs experiment RUN --name driven                   # PLS, PLS_blind with slow commands
    python -m vs_paper.jobs status RUN                 # running?, each policy's iteration, the log's end
    python -m vs_paper.jobs wait RUN --seconds 300     # until the job ends or the time is up
    python -m vs_paper.jobs stop RUN                   # SIGTERM: checkpoint after this iteration, exit
    python -m vs_paper.jobs resume RUN                 # the same job again with --resume (after a stop,
                                                       # a preemption, a lost machine whose RUN was kept)
    python -m vs_paper.jobs collect RUN DEST           # the policies (no optimizer state) packed into DEST

RUN holds ``job.json`` (the command, commit, pid, start time), ``train.log`` and ``policies/`` (the train
``--out-root``). The job runs in a session of its own (it outlives the shell, an ssh or a batch script's
step) and checkpoints on SIGTERM (a scheduler's preemption notice, ``stop``) before exiting, so
``resume`` continues from the last checkpoint. ``collect`` packs every policy folder (params, configs,
meta, metrics) into ``<top>_<k>.tgz`` files of at most ``--per-file`` policies, whole files only, to copy
off a machine before it goes; ``scripts/unpack_gpu.sh DEST`` unpacks them into data/policies (or any root).
The continuation and the named experiments are data (:mod:`vs_paper.experiments`) that ``continue`` and
``experiment`` turn into a job.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tarfile
import time
from pathlib import Path

from vs_paper import paper
from vs_paper.experiments import ARMS, CONTINUATION, CONTINUE_TO, EXPERIMENTS, SUPERSEDED

JOB = "job.json"
LOG = "train.log"
POLICIES = "policies"
_CHILDREN: dict[int, subprocess.Popen] = {}  # jobs this process started (to reap them when they end)


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1) + "\n")
    tmp.replace(path)


def read_job(run: str | os.PathLike) -> dict:
    path = Path(run) / JOB
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no job was started in {run}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not a job file ({e})") from None


def _alive(pid: int) -> bool:
    if pid in _CHILDREN:
        return _CHILDREN[pid].poll() is None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a pid taken over by another program is not our job
        stat = Path(f"/proc/{pid}/stat").read_text()
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return True
    return stat.rsplit(")", 1)[-1].split()[0] != "Z" and "vs_paper" in cmdline


def running(run: str | os.PathLike) -> bool:
    """True while the job started in ``run`` is alive."""
    try:
        pid = read_job(run)["pid"]
    except FileNotFoundError:
        return False
    return pid is not None and _alive(int(pid))  # None: a job of programs whose driver has not started


def _launch(run: Path, cmd: list[str], fields: dict, commit: str | None, banner: bool) -> dict:
    """Start ``cmd`` detached in ``run`` (its own session, output to ``run/train.log``) and return the job
    that ``run/job.json`` then holds: ``fields`` with the command, commit, pid and start time. The file is
    written before the process starts too (pid None), so that a driver can read its programs from it."""
    from vs_paper.provenance import git_commit

    if running(run):
        raise RuntimeError(f"{run}: a job is running already (pid {read_job(run)['pid']}); stop it first")
    commit = commit or os.environ.get("VS_PAPER_COMMIT") or git_commit()
    if commit == "unknown":
        raise ValueError("no git checkout here: pass --commit <the commit this copy of the code was made from>")
    run.mkdir(parents=True, exist_ok=True)
    job = {"command": cmd, **fields, "commit": commit, "pid": None,
           "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    _write_json(run / JOB, job)
    env = {**os.environ, "VS_PAPER_COMMIT": commit, "PYTHONUNBUFFERED": "1"}
    with open(run / LOG, "ab") as log:
        if banner:
            log.write(f"\n== {job['started_utc']} {' '.join(cmd)}\n".encode())
            log.flush()
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                             start_new_session=True)
    _CHILDREN[p.pid] = p
    job["pid"] = p.pid
    _write_json(run / JOB, job)
    return job


def start(run: str | os.PathLike, train_args: list[str], commit: str | None = None) -> dict:
    """Start ``python -m vs_paper.training TRAIN_ARGS`` detached, logging to ``run/train.log``; ``--out-root``
    defaults to ``run/policies``. ``commit``: what meta.json records (needed where the copy has no .git)."""
    run = Path(run)
    args = list(train_args)
    if "--policies" in args and "--out-root" not in args:
        args += ["--out-root", str(run / POLICIES)]
    return _launch(run, [sys.executable, "-m", "vs_paper.training", *args], {"train_args": args}, commit, banner=True)


def start_programs(run: str | os.PathLike, programs: list[dict], commit: str | None = None,
                   budget_s: float | None = None) -> dict:
    """Start a job of several training programs run one after the other (``programs``: ``[{"name", "train_args"}]``)
    in ``run``: a detached driver (``python -m vs_paper.jobs drive RUN``) runs each ``vs_paper.training
    TRAIN_ARGS`` in turn, logging to ``run/train.log``, each with what is left of ``budget_s`` [s] as its
    ``--time-budget``. ``stop`` (SIGTERM) checkpoints the program in flight and starts no other; ``resume``
    starts the driver again, and each program continues its policies (its train args carry ``--resume``)."""
    run = Path(run)
    return _launch(run, [sys.executable, "-m", "vs_paper.jobs", "drive", str(run)],
                   {"programs": programs, "budget_s": budget_s}, commit, banner=False)


def drive(run: str | os.PathLike) -> int:
    """The driver of :func:`start_programs` (run detached by it): each program of ``run/job.json`` in turn;
    SIGTERM is passed to the program in flight, and no later program starts. Returns the first nonzero
    exit status, else 0."""
    run = Path(run)
    job = read_job(run)
    deadline = None if job.get("budget_s") is None else time.monotonic() + float(job["budget_s"])
    state = {"child": None, "stop": False}

    def on_term(signum, frame):
        state["stop"] = True
        if state["child"] is not None and state["child"].poll() is None:
            state["child"].send_signal(signal.SIGTERM)

    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, on_term)
    rc = 0
    for prog in job["programs"]:
        left = None if deadline is None else deadline - time.monotonic()
        if state["stop"] or (left is not None and left < 30):
            print(f"== {prog['name']}: not started ({'stopped' if state['stop'] else 'no time left'})", flush=True)
            continue
        args = list(prog["train_args"]) + ([] if left is None else ["--time-budget", f"{left:.0f}"])
        cmd = [sys.executable, "-m", "vs_paper.training", *args]
        print(f"\n== {time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())} {prog['name']}: {' '.join(cmd)}", flush=True)
        state["child"] = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
        code = state["child"].wait()
        print(f"== {prog['name']}: exit {code}", flush=True)
        rc = rc or code
    return rc


def experiment(run: str | os.PathLike, commit: str | None = None, iterations: int | None = None,
               budget_s: float = 1500.0, source: str | os.PathLike | None = None, seed: int = 0,
               checkpoint_every: int = 10, extra: list[str] = (), name: str = "authors_code") -> dict:
    """Start the experiment ``name`` of :data:`vs_paper.experiments.EXPERIMENTS` in ``run`` as one job of
    programs (:func:`start_programs`), each to ``iterations`` (default: the experiment's). ``source`` (e.g.
    data/training): continue the copies of its ``<arm>/<policy>/seed<N>`` folders found there (a run
    collected from a machine that went away)."""
    import shutil

    if name not in EXPERIMENTS:
        raise ValueError(f"experiment {name!r}: the experiments are {', '.join(EXPERIMENTS)}")
    plan, default_iterations = EXPERIMENTS[name]
    iterations = default_iterations if iterations is None else iterations
    programs = []
    for arm, (preset, pols) in plan.items():
        for n in pols:
            src = None if source is None else Path(source) / arm / n / f"seed{seed}"
            if src is not None and (src / "params.npz").is_file():
                dst = Path(run) / POLICIES / arm / n / f"seed{seed}"
                if dst.exists():
                    shutil.rmtree(dst)
                shutil.copytree(src, dst)
        programs.append({"name": arm, "train_args": [
            "--preset", preset, "--policies", *pols, "--seeds", str(seed), "--iterations", str(iterations),
            "--checkpoint-every", str(checkpoint_every), "--out-root", str(Path(run) / POLICIES / arm), "--resume",
            *extra]})
    return start_programs(run, programs, commit, budget_s)


def policy_folders(run: str | os.PathLike) -> list[Path]:
    """Every policy folder (one with a params.npz) under ``run/policies``, sorted."""
    root = Path(run) / POLICIES
    return sorted(p.parent for p in root.glob("**/params.npz") if "checkpoints" not in p.parts)


def status(run: str | os.PathLike, log_lines: int = 5) -> dict:
    """``{"running", "pid", "commit", "policies": {folder: {"iterations", "env_steps"}}, "log"}``: the
    iterations of each policy's last checkpoint (meta.json) and the log's last lines."""
    run = Path(run)
    job = read_job(run)
    pols = {}
    for d in policy_folders(run):
        meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
        pols[d.relative_to(run / POLICIES).as_posix()] = {"iterations": meta.get("iterations"),
                                                          "env_steps": meta.get("env_steps")}
    log = (run / LOG).read_bytes()[-20000:].decode(errors="replace").replace("\r", "\n") if (run / LOG).is_file() else ""
    tail = [line for line in log.splitlines() if line.strip()][-log_lines:]
    return {"running": running(run), "pid": job["pid"], "commit": job["commit"], "policies": pols, "log": tail}


def wait(run: str | os.PathLike, seconds: float, poll: float = 2.0) -> bool:
    """Wait until the job ends or ``seconds`` pass; True if it ended."""
    end = time.monotonic() + seconds
    while running(run) and time.monotonic() < end:
        time.sleep(min(poll, max(0.0, end - time.monotonic())))
    return not running(run)


def stop(run: str | os.PathLike, timeout: float = 180.0) -> bool:
    """SIGTERM the job (it checkpoints after its current iteration and exits); True once it has ended."""
    job = read_job(run)
    if running(run):
        os.kill(int(job["pid"]), signal.SIGTERM)
    return wait(run, timeout, poll=0.5)


def resume(run: str | os.PathLike, commit: str | None = None) -> dict:
    """Start the job of ``run/job.json`` again with ``--resume``: every policy continues from its last
    checkpoint in ``run/policies``."""
    job = read_job(run)
    if "programs" in job:  # their train args carry --resume already
        return start_programs(run, job["programs"], commit or job.get("commit"), job.get("budget_s"))
    args = list(job["train_args"])
    if "--resume" not in args:
        args.append("--resume")
    return start(run, args, commit)


#: the most of the log :func:`collect` brings back [bytes] (a device call returns files of limited size)
LOG_BYTES = 200_000


def condensed_log(log: bytes, limit: int = LOG_BYTES) -> bytes:
    """``log`` as a terminal shows it: of a line's carriage-return updates (the progress bars, hundreds a
    line) only the last. Over ``limit`` bytes even so: its first quarter and its end, cut at line breaks,
    with a line between them saying how many bytes were left out. The per-iteration numbers the bars
    showed are in each policy's metrics.csv."""
    lines = []
    for line in log.split(b"\n"):
        parts = [p for p in line.split(b"\r") if p.strip()]
        lines.append(parts[-1] if parts else b"")
    out = b"\n".join(lines)
    if len(out) <= limit:
        return out
    head = out[:limit // 4].rsplit(b"\n", 1)[0]
    tail = out[len(out) - (limit - len(head) - 80):].split(b"\n", 1)[-1]
    gap = len(out) - len(head) - 1 - len(tail)  # the bytes between the head's line break and the tail
    return head + f"\n[... {gap} bytes of the log left out here ...]\n".encode() + tail


def collect(run: str | os.PathLike, dest: str | os.PathLike, per_file: int = 4) -> list[Path]:
    """Pack every policy folder of ``run`` into ``dest/<top>_<k>.tgz`` (``top``: the first folder below
    ``run/policies``, the arm or the policy name), at most ``per_file`` policies each, without optimizer
    checkpoints or temporary files; also ``dest/train.log`` (the log condensed: :func:`condensed_log`).
    Returns the files."""
    if per_file < 1:
        raise ValueError(f"per_file={per_file}: at least 1")
    run, dest = Path(run), Path(dest)
    root = run / POLICIES
    dest.mkdir(parents=True, exist_ok=True)
    groups: dict[str, list[Path]] = {}
    for d in policy_folders(run):
        groups.setdefault(d.relative_to(root).parts[0], []).append(d)
    out = []
    for top, dirs in groups.items():
        for k in range(0, len(dirs), per_file):
            path = dest / f"{top}_{k // per_file + 1}.tgz"
            tmp = path.with_name(path.name + ".tmp")
            with tarfile.open(tmp, "w:gz") as tar:
                for d in dirs[k:k + per_file]:
                    for f in sorted(d.iterdir()):
                        if f.is_file() and not f.name.endswith(".tmp"):
                            tar.add(f, arcname=f.relative_to(root).as_posix())
            tmp.replace(path)
            out.append(path)
    if (run / LOG).is_file():
        (dest / LOG).write_bytes(condensed_log((run / LOG).read_bytes()))
        out.append(dest / LOG)
    return out


def continuation(run: str | os.PathLike, job: int, arm: str | None = None, source: str | os.PathLike = "data/policies",
                 iterations: int = CONTINUE_TO, budget_s: float = 1500.0, extra: list[str] = ()) -> list[str]:
    """Copy the committed policies job ``job`` continues into ``run/policies/<arm>/<policy>/seed<N>/`` and
    return its train arguments (:data:`vs_paper.experiments.CONTINUATION`). Jobs 2 and 3 need the ``arm`` job 1
    decided."""
    import shutil

    from vs_paper import arms

    if job not in CONTINUATION:
        raise ValueError(f"job {job}: the continuation has jobs {sorted(CONTINUATION)}")
    if job in SUPERSEDED:
        raise ValueError(f"job {job} of the continuation is superseded by the authors'-code experiment "
                         "(docs/authors_code.md): run `python -m vs_paper.jobs experiment` instead")
    seed, plan = CONTINUATION[job]
    if plan is None:
        if arm is None:
            raise ValueError(f"job {job} continues under the arm job 1 decided: give it (one of {', '.join(ARMS)})")
        arms.overrides(arm)
        plan = {arm: paper.POLICIES}
    elif arm is not None:
        raise ValueError(f"job {job} has its arms fixed ({', '.join(plan)}); leave the arm out")
    source = Path(source)
    missing = [str(source / n / f"seed{seed}") for p in plan.values() for n in p
               if not (source / n / f"seed{seed}" / "params.npz").is_file()]
    if missing:
        raise FileNotFoundError(f"not in this tree: {', '.join(sorted(set(missing)))}")
    for a, pols in plan.items():
        for n in pols:
            dst = Path(run) / POLICIES / a / n / f"seed{seed}"
            if dst.exists():
                shutil.rmtree(dst)
            shutil.copytree(source / n / f"seed{seed}", dst)
    args = ["--policies", *paper.POLICIES, "--seeds", str(seed), "--resume", "--iterations", str(iterations),
            "--time-budget", f"{budget_s:g}", "--checkpoint-every", "10"]
    for a in sorted(plan, key=lambda a: a != "A"):  # A first, as the runs of job 1 were started
        args += arms.flags(a, "arm")
    for a, pols in plan.items():
        if tuple(pols) != paper.POLICIES:
            args += ["--arm-policies", a, *pols]
    return args + list(extra)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m vs_paper.jobs", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("start", help="start vs_paper.training detached: start RUN [--commit SHA] -- TRAIN_ARGS")
    s.add_argument("run", type=Path)
    s.add_argument("--commit")
    c = sub.add_parser("continue", help="one job of the continuation (docs/stiffness_experiment.md); -- more train flags")
    c.add_argument("run", type=Path)
    c.add_argument("--job", type=int, required=True, choices=sorted(CONTINUATION))
    c.add_argument("--arm", help="jobs 2 and 3: the arm job 1 decided")
    c.add_argument("--from", dest="source", type=Path, default=Path("data/policies"))
    c.add_argument("--iterations", type=int, default=CONTINUE_TO)
    c.add_argument("--budget", type=float, default=1500.0, help="seconds of training before it checkpoints and stops")
    c.add_argument("--commit")
    e = sub.add_parser("experiment", help="a named experiment: the authors'-code experiment (docs/authors_code.md) or "
                                          "--name driven (docs/gpu.md); -- more train flags")
    e.add_argument("run", type=Path)
    e.add_argument("--name", choices=sorted(EXPERIMENTS), default="authors_code")
    e.add_argument("--commit")
    e.add_argument("--iterations", type=int, default=None,
                   help=f"default: the experiment's ({', '.join(f'{k} {v[1]}' for k, v in EXPERIMENTS.items())})")
    e.add_argument("--budget", type=float, default=1500.0, help="seconds of training for all its programs together")
    e.add_argument("--from", dest="source", type=Path, help="continue the copies found here (e.g. data/training)")
    e.add_argument("--checkpoint-every", type=int, default=10)
    d = sub.add_parser("drive", help=argparse.SUPPRESS)
    d.add_argument("run", type=Path)
    for name in ("status", "stop", "resume"):
        x = sub.add_parser(name)
        x.add_argument("run", type=Path)
        if name == "resume":
            x.add_argument("--commit")
    w = sub.add_parser("wait")
    w.add_argument("run", type=Path)
    w.add_argument("--seconds", type=float, default=240.0)
    k = sub.add_parser("collect")
    k.add_argument("run", type=Path)
    k.add_argument("dest", type=Path)
    k.add_argument("--per-file", type=int, default=4)
    return p


def main(argv=None) -> int:
    p = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    # what follows "--" goes to vs_paper.training (start: all its flags; continue: more of them)
    after = argv[argv.index("--") + 1:] if "--" in argv else []
    a = p.parse_args(argv[:argv.index("--")] if "--" in argv else argv)
    if after and a.cmd not in ("start", "continue", "experiment"):
        p.error(f"{a.cmd} takes no train flags after --")
    try:
        if a.cmd in ("start", "continue"):
            if a.cmd == "start":
                targs = after
                if not targs:
                    p.error("start RUN -- TRAIN_ARGS: give the train flags after --")
            else:
                targs = continuation(a.run, a.job, a.arm, a.source, a.iterations, a.budget, after)
            job = start(a.run, targs, a.commit)
            print(f"{a.run}: job pid {job['pid']}, commit {job['commit']}: {' '.join(job['command'][1:])}")
        elif a.cmd == "experiment":
            job = experiment(a.run, a.commit, a.iterations, a.budget, a.source, checkpoint_every=a.checkpoint_every,
                             extra=after, name=a.name)
            print(f"{a.run}: job pid {job['pid']}, commit {job['commit']}: "
                  + "; then ".join(f"{p['name']} ({' '.join(p['train_args'][:6])} ...)" for p in job["programs"]))
        elif a.cmd == "drive":
            return drive(a.run)
        elif a.cmd == "resume":
            job = resume(a.run, a.commit)
            print(f"{a.run}: resumed, pid {job['pid']}")
        elif a.cmd == "status" or a.cmd == "wait":
            if a.cmd == "wait":
                wait(a.run, a.seconds)
            st = status(a.run)
            print(f"{a.run}: {'running' if st['running'] else 'not running'} (pid {st['pid']}, commit {st['commit']})")
            for name, v in st["policies"].items():
                print(f"  {name}: {v['iterations']} iterations, {(v['env_steps'] or 0) / 1e6:.1f} M env steps")
            print("\n".join("  | " + line for line in st["log"]))
        elif a.cmd == "stop":
            print(f"{a.run}: {'stopped' if stop(a.run) else 'still running after 180 s'}")
        elif a.cmd == "collect":
            for f in collect(a.run, a.dest, a.per_file):
                print(f"{f}: {f.stat().st_size / 1e6:.1f} MB")
    except (OSError, ValueError, RuntimeError) as e:
        print(f"vs_paper.jobs {a.cmd}: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
