"""The shell scripts of scripts/: they run on the GPU machine or around a device call, where a syntax error
costs a device session, so every one must at least parse, and the wheel script must refuse bad input
before it downloads anything."""
import json
import shutil
import subprocess
import tarfile
import sys
import time
from pathlib import Path

import pytest
from conftest import load_module, scratch_repo

SCRIPTS = sorted((Path(__file__).parents[1] / "scripts").glob("*.sh"))


def test_there_are_scripts():
    assert {"gpu.sh", "gpu_wheels.sh", "device_slim.sh", "unpack_gpu.sh", "unit.sh"} <= {p.name for p in SCRIPTS}


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_script_parses(script):
    r = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_gpu_wheels_packs_the_menagerie_go2_xml_or_says_what_is_missing(tmp_path):
    """MENAGERIE_GO2: the two XML files into .whl_go2/unitree_go2/ (ignored, carried), nothing else; a
    folder without them is refused before any download."""
    (tmp_path / "scripts").mkdir()
    (tmp_path / ".git" / "info").mkdir(parents=True)
    shutil.copy(Path(__file__).parents[1] / "scripts" / "gpu_wheels.sh", tmp_path / "scripts")
    src = tmp_path / "menagerie" / "unitree_go2"
    src.mkdir(parents=True)
    (src / "scene_mjx.xml").write_text("<mujoco/>")
    env = {"PATH": "/usr/bin:/bin", "WHEELS": "nothing-to-download", "MENAGERIE_GO2": str(src)}
    r = subprocess.run(["bash", str(tmp_path / "scripts" / "gpu_wheels.sh")], capture_output=True, text=True,
                       env=env, timeout=60)
    assert r.returncode != 0 and "go2_mjx.xml not found" in r.stderr
    assert not (tmp_path / ".whl_go2").exists()
    (src / "go2_mjx.xml").write_text("<mujoco/>")
    (src / "assets").mkdir()
    (src / "assets" / "base_0.obj").write_text("v 0 0 0")
    r = subprocess.run(["bash", str(tmp_path / "scripts" / "gpu_wheels.sh")], capture_output=True, text=True,
                       env=env, timeout=120)  # the download of "nothing-to-download" fails after the copy
    assert sorted(p.name for p in (tmp_path / ".whl_go2" / "unitree_go2").iterdir()) == ["go2_mjx.xml", "scene_mjx.xml"]
    assert "/.whl_go2/" in (tmp_path / ".git" / "info" / "exclude").read_text().split()


@pytest.mark.parametrize("menagerie, message", [(None, "PEER=1 needs MENAGERIE"),
                                                ("/nonexistent/menagerie", "go1.xml not found")])
def test_gpu_wheels_peer_needs_a_menagerie(tmp_path, menagerie, message):
    # a copy in a scratch "repo": the script cds to its parent folder and writes .git/info/exclude there
    (tmp_path / "scripts").mkdir()
    (tmp_path / ".git" / "info").mkdir(parents=True)
    shutil.copy(Path(__file__).parents[1] / "scripts" / "gpu_wheels.sh", tmp_path / "scripts")
    env = {"PATH": "/usr/bin:/bin", "PEER": "1", "WHEELS": "nothing-to-download"}
    if menagerie:
        env["MENAGERIE"] = menagerie
    r = subprocess.run(["bash", str(tmp_path / "scripts" / "gpu_wheels.sh")], capture_output=True, text=True,
                       env=env, timeout=60)
    assert r.returncode != 0
    assert message in r.stderr
    assert not list(tmp_path.glob(".whl*/*"))  # refused before any download


def test_device_slim_keeps_a_folder_below_a_results_folder(tmp_path):
    """`device_slim.sh on data/policies/PLS/seed0` ships that one policy and leaves the rest of
    data/policies out; `off` puts the index back as committed; a KEEP path it cannot honour is refused."""
    repo = tmp_path / "repo"
    (repo / "scripts").mkdir(parents=True)
    shutil.copy(Path(__file__).parents[1] / "scripts" / "device_slim.sh", repo / "scripts")
    files = ["data/policies/PLS/seed0/params.npz", "data/policies/PLS/seed1/params.npz",
             "data/policies/P20/seed0/params.npz", "data/policies/README.md", "data/training/PLS/seed1/params.npz",
             "figures/a.png", "benchmarks/raw/a.txt", "vs_paper/x.py"]
    for f in files:
        (repo / f).parent.mkdir(parents=True, exist_ok=True)
        (repo / f).write_text(f)
    git = scratch_repo(repo)

    def slim(*args):
        return subprocess.run(["bash", str(repo / "scripts" / "device_slim.sh"), *args], capture_output=True,
                              text=True, timeout=60)

    r = slim("on", "data/policies/PLS/seed0")
    assert r.returncode == 0, r.stderr
    shipped = set(subprocess.run([*git, "ls-files"], capture_output=True, text=True).stdout.split())
    shipped |= set(subprocess.run([*git, "ls-files", "--others", "--exclude-standard"], capture_output=True,
                                  text=True).stdout.split())
    assert shipped == {"data/policies/PLS/seed0/params.npz", "scripts/device_slim.sh", "vs_paper/x.py"}
    assert slim("off").returncode == 0
    assert subprocess.run([*git, "status", "--porcelain"], capture_output=True, text=True).stdout == ""
    for bad, message in [("data/policies/PLS/seed9", "does not exist"), ("vs_paper", "is not under one of")]:
        r = slim("on", bad)
        assert r.returncode == 2 and message in r.stderr
    assert subprocess.run([*git, "status", "--porcelain"], capture_output=True, text=True).stdout == ""
    # in a worktree (.git is a file there) it slims that worktree's index alike
    wt = tmp_path / "wt"
    subprocess.run([*git, "worktree", "add", "-q", "--detach", str(wt)], check=True)
    r = subprocess.run(["bash", "scripts/device_slim.sh", "on", "data/policies/PLS/seed0"], cwd=wt,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    wgit = ["git", "-C", str(wt)]
    assert "data/policies/P20/seed0/params.npz" not in subprocess.run([*wgit, "ls-files"], capture_output=True,
                                                                       text=True).stdout.split()
    r = subprocess.run(["bash", "scripts/device_slim.sh", "off"], cwd=wt, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert subprocess.run([*wgit, "status", "--porcelain"], capture_output=True, text=True).stdout == ""


# a stand-in python3 hands `-m vs_paper.arms` (the arms' flags, printed for the shell scripts) and `-c` (the
# policies of vs_paper.paper) to the real one
_ARMS_REAL = f'#!/bin/sh\ncase "$*" in *vs_paper.arms*|-c*) exec {sys.executable} "$@" ;; esac\n'


@pytest.mark.parametrize("arm, flags", [
    ("control", ""),
    ("A", "--set reward_params.kp_limit_units=nm_per_rad"),
    ("B", "--set reward_params.kp_limit_units=nm_per_rad --set saturate_kp=false --set init_std=1.0"),
])
def test_gpu_retrain_starts_the_five_variable_modes_at_the_chosen_arm(tmp_path, arm, flags):
    """``ARM=<arm> gpu.sh retrain`` is one ``vs_paper.jobs start``: the five variable-stiffness policies,
    seeds 0-2, 1030 iterations, with the arm's overrides as train flags; an unknown arm is refused before
    anything starts."""
    run, env = _stand_in_gpu(tmp_path)
    root = Path(__file__).parents[1]
    r = subprocess.run(["bash", "scripts/gpu.sh", "retrain"], cwd=root, env={**env, "ARM": arm},
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "the job exited already" in r.stderr  # the stand-in started nothing
    calls = [" ".join(c.split()) for c in (run / "calls").read_text().splitlines() if "jobs start" in c]
    assert calls == [" ".join(f"-m vs_paper.jobs start {run} --commit abc123 -- --policies PJS PLS IJS HJLS "
                              f"PLS_blind --seeds 0 1 2 --iterations 1030 --time-budget 1500 --checkpoint-every 20 "
                              f"{flags}".split())]
    (run / "calls").unlink()
    r = subprocess.run(["bash", "scripts/gpu.sh", "retrain"], cwd=root, env={**env, "ARM": "C"},
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "valid arms are control, A, B" in r.stderr
    assert not (run / "calls").exists() or "vs_paper.jobs" not in (run / "calls").read_text()


def test_gpu_start_resumes_copies_of_the_shipped_policies(tmp_path):
    """``RESUME=1 gpu.sh start`` copies ROOT's folders of POLICIES x SEEDS into the run folder and starts
    ``vs_paper.jobs start ... --resume`` on them; a policy that was not shipped is left out."""
    run, env = _stand_in_gpu(tmp_path)
    root = tmp_path / "repo"
    shutil.copytree(Path(__file__).parents[1] / "scripts", root / "scripts")
    (root / ".whl").mkdir()
    for n in ("PLS", "IJS"):
        (root / "data" / "training" / n / "seed1").mkdir(parents=True)
        (root / "data" / "training" / n / "seed1" / "params.npz").write_text(n)
    r = subprocess.run(["bash", "scripts/gpu.sh", "start"], cwd=root, capture_output=True, text=True, timeout=60,
                       env={**env, "RESUME": "1", "ROOT": "data/training", "POLICIES": "PLS IJS HJLS", "SEEDS": "1",
                            "BENCH_S": "0", "SITE": str(tmp_path / "site")})
    assert r.returncode == 1 and "the job exited already" in r.stderr
    calls = [" ".join(c.split()) for c in (run / "calls").read_text().splitlines() if "jobs start" in c]
    assert calls == [f"-m vs_paper.jobs start {run} --commit abc123 -- --policies PLS IJS HJLS --seeds 1 "
                     "--iterations 100000 --time-budget 1200 --checkpoint-every 20 --resume"]
    assert sorted(p.parent.name for p in (run / "policies").glob("*/seed1")) == ["IJS", "PLS"]
    assert (run / "policies" / "IJS" / "seed1" / "params.npz").read_text() == "IJS"


def _stand_in_gpu(tmp_path):
    """A bin/ folder with a python3 that records its calls and an nvidia-smi, the run folder, and the env
    gpu.sh runs with."""
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    (bin_ / "python3").write_text(_ARMS_REAL + 'echo "$VS_PAPER_COMMIT $*" >> "$RUN/calls"\n')
    (bin_ / "nvidia-smi").write_text("#!/bin/sh\necho stand-in GPU\n")
    for f in bin_.iterdir():
        f.chmod(0o755)
    run = tmp_path / "run"
    run.mkdir()
    return run, {"PATH": f"{bin_}:/usr/bin:/bin", "RUN": str(run), "COMMIT": "abc123", "WAIT": "0",
                 "HOME": str(tmp_path)}


def test_gpu_start_trains_the_paper_policies_and_the_experiments_go_to_vs_paper_jobs(tmp_path):
    """``gpu.sh start`` without POLICIES trains vs_paper/paper.py's policies; ``experiment`` and ``driven``
    are ``vs_paper.jobs experiment`` with the experiment's name, the commit and the budget."""
    from vs_paper import paper

    run, env = _stand_in_gpu(tmp_path)
    root = Path(__file__).parents[1]
    env = {**env, "BENCH_S": "0", "SITE": str(tmp_path)}
    for cmd, extra in (("start", {}), ("experiment", {"BUDGET": "900"}), ("driven", {})):
        r = subprocess.run(["bash", "scripts/gpu.sh", cmd], cwd=root, env={**env, **extra}, capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 1 and "the job exited already" in r.stderr, r.stderr  # the stand-in started nothing
    calls = [" ".join(c.split()) for c in (run / "calls").read_text().splitlines() if "jobs start" in c or "jobs exp" in c]
    assert calls == [f"-m vs_paper.jobs start {run} --commit abc123 -- --policies {' '.join(paper.POLICIES)} --seeds 0 "
                     "--iterations 100000 --time-budget 1200 --checkpoint-every 20",
                     f"-m vs_paper.jobs experiment {run} --name authors_code --commit abc123 --budget 900",
                     f"-m vs_paper.jobs experiment {run} --name driven --commit abc123 --budget 1500"]


def test_gpu_card_names_its_commands_and_needs_out(tmp_path):
    """scripts/gpu_card.py (gpu.sh bench | profile | paper) refuses before it runs anything."""
    card = str(Path(__file__).parents[1] / "scripts" / "gpu_card.py")
    env = {"PATH": "/usr/bin:/bin", "RUN": str(tmp_path / "run"), "SITE": str(tmp_path / "site")}
    r = subprocess.run([sys.executable, card, "nonsense"], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2 and "bench,profile,paper,paper_collect,env_timing" in r.stderr
    r = subprocess.run([sys.executable, card, "bench"], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2 and "set OUT" in r.stderr
    for commit in (None, "", "HEAD"):  # the copy has no .git: its tables would say "vs_paper unknown"
        r = subprocess.run([sys.executable, card, "paper"], capture_output=True, text=True, cwd=tmp_path, timeout=60,
                           env={**env, "OUT": str(tmp_path), **({} if commit is None else {"COMMIT": commit})})
        assert r.returncode == 2 and "set COMMIT" in r.stderr and not (tmp_path / "paper.log").exists()
    r = subprocess.run([sys.executable, card, "paper"], capture_output=True, text=True, cwd=tmp_path, timeout=60,
                       env={**env, "OUT": str(tmp_path), "COMMIT": "bb3a2ef"})
    assert r.returncode == 1 and "no notebook stack here" in r.stderr and not (tmp_path / "paper.log").exists()
    (tmp_path / "site").mkdir()
    (tmp_path / "site" / ".paper_installed").touch()
    r = subprocess.run([sys.executable, card, "paper"], capture_output=True, text=True, cwd=tmp_path, timeout=60,
                       env={**env, "OUT": str(tmp_path), "COMMIT": "bb3a2ef"})
    assert r.returncode == 1 and "no data/policies in this tree: carry .whl_policies" in r.stderr


def test_gpu_card_runs_make_paper_detached_in_a_copy_and_collects_it(tmp_path):
    """``DETACH=1 gpu.sh paper`` runs make paper (a stand-in here) in a copy of the tree under RUN, past the
    call, with the policies unpacked from a carried .whl_policies; a second start while it runs is refused;
    ``paper_collect`` waits for it, then packs its exit status, time, log and tables into OUT, saying which
    tables the run changed. The shipped tree's tables are not written."""
    card = str(Path(__file__).parents[1] / "scripts" / "gpu_card.py")
    tree, site, run, out, bin_ = (tmp_path / n for n in ("tree", "site", "run", "out", "bin"))
    for d in (tmp_path / "src" / "data" / "policies" / "PLS" / "seed0", tree / ".whl_policies", site, run, out, bin_):
        d.mkdir(parents=True)
    (tmp_path / "src" / "data" / "policies" / "PLS" / "seed0" / "params.npz").write_text("p")
    with tarfile.open(tree / ".whl_policies" / "policies.tar.gz", "w:gz") as tar:  # as gpu_wheels.sh packs it
        tar.add(tmp_path / "src" / "data", arcname="data")
    (tree / ".whl_policies" / "COMMIT").write_text("bb3a2ef2713d7305b818f4843281eb605fc8488e\n")
    (tree / "figures" / "tables").mkdir(parents=True)
    (tree / "figures" / "tables" / "shipped.csv").write_text("cpu")  # a table the run does not rewrite
    (site / ".paper_installed").touch()
    # the sleep: file times are coarser than time.time() (a kernel tick); a real table comes seconds after the start
    (bin_ / "make").write_text('#!/bin/sh\nsleep 0.2\nmkdir -p figures/tables\n'
                               'echo "$* commit=$VS_PAPER_COMMIT" > figures/tables/args.csv\n'
                               'echo "out/notebooks/03_push.ipynb: ran in 1 s"\nsleep 2\nexit 3\n')
    (bin_ / "nvidia-smi").write_text("#!/bin/sh\necho stand-in GPU\n")
    for f in bin_.iterdir():
        f.chmod(0o755)
    env = {"PATH": f"{bin_}:/usr/bin:/bin", "RUN": str(run), "SITE": str(site), "OUT": str(out), "DETACH": "1",
           "COMMIT": "bb3a2ef2713d7305b818f4843281eb605fc8488e"}
    r = subprocess.run([sys.executable, card, "paper"], capture_output=True, text=True, env=env, cwd=tree, timeout=60)
    assert r.returncode == 0 and "detached" in r.stdout, r.stderr
    assert "data/policies unpacked from .whl_policies/policies.tar.gz (committed at bb3a2ef)" in r.stdout
    assert (run / "paper_tree" / "data" / "policies" / "PLS" / "seed0" / "params.npz").read_text() == "p"
    assert not (run / "paper_tree" / ".whl_policies").exists()  # the copy leaves the carried folders behind
    r = subprocess.run([sys.executable, card, "paper"], capture_output=True, text=True, env=env, cwd=tree, timeout=60)
    assert r.returncode == 1 and "running already" in r.stdout
    r = subprocess.run([sys.executable, card, "paper_collect"], capture_output=True, text=True,
                       env={**env, "WAIT": "30"}, cwd=tree, timeout=60)
    assert r.returncode == 0, r.stderr
    assert (out / "paper_time.txt").read_text().startswith("make paper: exit 3 after ")
    assert "stand-in GPU" in (out / "paper_time.txt").read_text() and "ran in 1 s" in (out / "paper.log").read_text()
    with tarfile.open(out / "paper_tables.tgz") as tar:
        args = tar.extractfile("figures/tables/args.csv").read().decode()
    assert "GPU=1" in args and f"PYTHONPATH={site}:{run / 'paper_tree'}" in args
    assert args.strip().endswith("commit=bb3a2ef")  # what the tables' provenance reads, shortened as they show it
    assert (out / "paper_tables.txt").read_text().splitlines() == [
        "changed by this run  figures/tables/args.csv", "as shipped  figures/tables/shipped.csv"]
    assert not (tree / "figures" / "tables" / "args.csv").exists()  # make ran in the copy


def test_gpu_continue_hands_the_job_to_vs_paper_jobs(tmp_path):
    """``JOB=1 gpu.sh continue`` is ``python -m vs_paper.jobs continue $RUN --job 1`` with the commit, the
    iteration target and the budget (the job itself: tests/test_jobs.py); ARM and EXTRA pass through;
    continue-collect waits, then packs four policies a tarball into $OUT."""
    run, env = _stand_in_gpu(tmp_path)
    root = Path(__file__).parents[1]
    r = subprocess.run(["bash", "scripts/gpu.sh", "continue"], cwd=root, env={**env, "JOB": "1", "BUDGET": "900", "WAIT": "0"},
                       capture_output=True, text=True, timeout=60)
    calls = [" ".join(c.split()) for c in (run / "calls").read_text().splitlines() if "vs_paper.jobs" in c]
    assert f"-m vs_paper.jobs continue {run} --job 1 --commit abc123 --budget 900" in calls  # its own iterations
    assert r.returncode == 1 and "the job exited already" in r.stderr  # the stand-in started nothing
    (run / "calls").unlink()
    subprocess.run(["bash", "scripts/gpu.sh", "continue"], cwd=root, capture_output=True, text=True, timeout=60,
                   env={**env, "JOB": "2", "ARM": "A", "EXTRA": "--set num_envs=8"})
    calls = [" ".join(c.split()) for c in (run / "calls").read_text().splitlines() if "jobs continue" in c]
    assert calls == [f"-m vs_paper.jobs continue {run} --job 2 --arm A --commit abc123 --budget 1500 -- --set num_envs=8"]
    (run / "calls").unlink()
    r = subprocess.run(["bash", "scripts/gpu.sh", "continue"], cwd=root, env={**env, "COMMIT": ""},
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "COMMIT" in r.stderr
    out = tmp_path / "out"
    r = subprocess.run(["bash", "scripts/gpu.sh", "continue-collect"], cwd=root, env={**env, "OUT": str(out)},
                       capture_output=True, text=True, timeout=60)
    calls = [" ".join(c.split()) for c in (run / "calls").read_text().splitlines() if "vs_paper.jobs" in c]
    assert any(c.endswith(f"vs_paper.jobs wait {run} --seconds 0") for c in calls)
    assert any(c.endswith(f"vs_paper.jobs collect {run} {out} --per-file 4") for c in calls)


def test_gpu_collect_and_stop_know_a_detached_bench(tmp_path):
    """A detached bench (``DETACH=1 gpu.sh bench``) is no vs_paper.jobs job: collect waits for its pid (not
    ``jobs wait``) before it packs, and stop sends it SIGTERM, as it does a detached make paper, which
    paper-collect brings back."""
    run, env = _stand_in_gpu(tmp_path)
    root = Path(__file__).parents[1]
    out = tmp_path / "out"
    out.mkdir()
    bench = subprocess.run(["bash", "-c", "sleep 2 >/dev/null 2>&1 & echo $!"], capture_output=True, text=True)
    (run / "bench.pid").write_text(bench.stdout.strip())
    t0 = time.monotonic()
    r = subprocess.run(["bash", "scripts/gpu.sh", "collect"], cwd=root, env={**env, "OUT": str(out), "WAIT": "30"},
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert time.monotonic() - t0 >= 1.5  # it waited for the bench
    calls = (run / "calls").read_text()
    assert "vs_paper.jobs collect" in calls and "vs_paper.jobs wait" not in calls
    sleeper = subprocess.run(["bash", "-c", "sleep 60 >/dev/null 2>&1 & echo $!"], capture_output=True, text=True)
    (run / "bench.pid").write_text(sleeper.stdout.strip())
    r = subprocess.run(["bash", "scripts/gpu.sh", "stop"], cwd=root, env=env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and "bench stopped" in r.stdout, r.stdout + r.stderr
    assert "vs_paper.jobs stop" not in (run / "calls").read_text()  # no training job here
    # a detached make paper (DETACH=1 gpu.sh paper: its own session) is stopped as a whole process group
    paper = subprocess.run(["bash", "-c", "setsid sleep 60 >/dev/null 2>&1 & echo $!"], capture_output=True, text=True)
    (run / "paper.pid").write_text(paper.stdout.strip())
    r = subprocess.run(["bash", "scripts/gpu.sh", "stop"], cwd=root, env=env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and "make paper stopped" in r.stdout, r.stdout + r.stderr
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and Path(f"/proc/{paper.stdout.strip()}").exists():
        time.sleep(0.1)
    assert not Path(f"/proc/{paper.stdout.strip()}").exists()
    subprocess.run(["bash", "scripts/gpu.sh", "paper-collect"], cwd=root, env={**env, "OUT": str(out)},
                   capture_output=True, text=True, timeout=60)
    assert "scripts/gpu_card.py paper_collect" in (run / "calls").read_text()


def test_unpack_replaces_each_arm_policy_folder_and_keeps_its_siblings(tmp_path):
    """unpack_gpu.sh on what vs_paper.jobs collect packed (<arm>/<name>/seed<N>/): each such folder is
    replaced whole, that policy's other seeds stay."""
    from vs_paper import jobs

    run = tmp_path / "run"
    for arm, pols in (("B", ("P20", "PLS", "IJS")), ("A", ("PLS",))):
        for n in pols:
            d = run / "policies" / arm / n / "seed0"
            (d / "checkpoints").mkdir(parents=True)
            (d / "params.npz").write_text(f"{arm}{n}")
            (d / "checkpoints" / "opt.npz").write_text("big")
    (run / "job.json").write_text('{"pid": 1, "commit": "x"}')
    out = tmp_path / "out"
    assert sorted(f.name for f in jobs.collect(run, out, per_file=2)) == ["A_1.tgz", "B_1.tgz", "B_2.tgz"]
    dest = tmp_path / "dest"
    (dest / "B" / "PLS" / "seed1").mkdir(parents=True)
    (dest / "B" / "PLS" / "seed0").mkdir(parents=True)
    (dest / "B" / "PLS" / "seed0" / "stale").write_text("old")
    r = subprocess.run(["bash", "scripts/unpack_gpu.sh", str(out), str(dest)], cwd=Path(__file__).parents[1],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (dest / "B" / "PLS" / "seed1").is_dir() and not (dest / "B" / "PLS" / "seed0" / "stale").exists()
    assert (dest / "A" / "PLS" / "seed0" / "params.npz").read_text() == "APLS"
    assert not (dest / "B" / "IJS" / "seed0" / "checkpoints").exists()


def _script(name: str):
    """scripts/<name>.py as a module (the folder is not a package)."""
    return load_module(Path(__file__).parents[1] / "scripts" / f"{name}.py")


def _stiffness_table():
    return _script("stiffness_table")


def _engine_check():
    return _script("engine_check")


def test_stiffness_table_rows_and_bad_folders(tmp_path, capsys):
    """One measured row becomes one markdown row with its groups' mean and range, CoT, push bins, stds and
    the walking check; a folder that holds no policy is refused before anything is measured."""
    t = _stiffness_table()
    row = {"mode": "PLS", "arm": "A", "commit": "abc1234", "env_steps": 252_000_000,
           "kp_groups": {"0.5": [20.0, 30.0, 40.0, 50.0], "1.0": [40.0, 40.0, 40.0, 40.0]},
           "cot": {"0.5": 0.61, "0.8": 0.66, "1": 0.7}, "stiffness_std": [0.4, 0.6, 0.5, 0.5],
           "target_std_mean": 0.25,
           "push": {"<200": {"ours": 97.5}, "<250": {"ours": 92.0}, "<300": {"ours": 85.25}},
           "walking_check": {"passes": True, "vx_mean": 0.481, "fell": False}}
    md = t.markdown([row], 2000).splitlines()
    assert md[2] == ("| PLS | A | abc1234 | 252.0 M | 35.0 [20.0–50.0] | 40.0 [40.0–40.0] | 0.610 / 0.660 / 0.700 | "
                     "97.5 / 92.0 / 85.2 | 0.50 [0.40–0.60] | 0.25 | passes (0.481 m/s) |")
    assert md[1].count("---") == md[0].count("|") - 1
    assert "PLS CoT 0.654 / 0.689 / 0.717" in md[-1]
    with pytest.raises(SystemExit):
        t.main([str(tmp_path)])
    assert "not a policy folder" in capsys.readouterr().err


def _arm_row(arm, mode, cot, push, passes=True):
    return {"folder": f"x/{arm}/{mode}", "arm": arm, "mode": mode, "cot": dict(zip(("0.5", "0.8", "1"), cot)),
            "push": {f"<{b}": {"ours": v} for b, v in zip((200, 250, 300), push)},
            "walking_check": {"passes": passes}}


def test_stiffness_decision_picks_the_walking_arm_closest_to_the_paper(tmp_path, capsys):
    """The decision rule: most CoT and push cells within the paper's tolerances among the arms whose every
    policy walks; a closer arm that does not walk loses; ties go to the smaller mean deviation; arms measured
    on different policies are refused; --decide reads a --json table."""
    t = _stiffness_table()
    pls_paper = ((0.654, 0.689, 0.717), (97.66, 92.34, 85.65))
    ijs_paper = ((0.797, 0.795, 0.807), (96.06, 93.53, 90.44))
    rows = [_arm_row("control", "PLS", (0.50, 0.54, 0.57), (98.4, 93.3, 85.0)),   # CoT 3 out, push 3 in
            _arm_row("control", "IJS", (0.49, 0.55, 0.57), (87.4, 77.9, 69.0)),   # all 6 out
            _arm_row("A", "PLS", (0.60, 0.65, 0.70), (97.0, 92.0, 84.0)),         # all 6 in
            _arm_row("A", "IJS", (0.60, 0.62, 0.65), (95.0, 90.0, 86.0)),         # CoT 3 out, push 3 in
            _arm_row("B", "PLS", *pls_paper),                                       # exact, but IJS falls
            _arm_row("B", "IJS", *ijs_paper, passes=False)]
    d = t.decide(rows)
    assert d["arm"] == "A" and d["arms"]["A"]["within"] == 9 and d["arms"]["control"]["within"] == 3
    assert d["arms"]["B"]["within"] == 12 and not d["arms"]["B"]["walks"] and "fails the walking check" in d["why"]
    rows[-1]["walking_check"]["passes"] = True
    assert t.decide(rows)["arm"] == "B"
    tie = [_arm_row("A", "PLS", (0.60, 0.65, 0.70), (97.0, 92.0, 84.0)),
           _arm_row("B", "PLS", (0.65, 0.69, 0.71), (97.5, 92.3, 85.6))]
    assert t.decide(tie)["arm"] == "B"  # both 6 of 6: B is closer
    assert t.decide([_arm_row("A", "PLS", *pls_paper, passes=False)])["arm"] is None
    with pytest.raises(ValueError, match="different policies"):
        t.decide(rows[:5])
    (tmp_path / "table.json").write_text(json.dumps(rows))
    assert t.main(["--decide", str(tmp_path / "table.json")]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("B: 12 of 12")
    (tmp_path / "bad.json").write_text("[{}]")
    with pytest.raises(SystemExit):
        t.main(["--decide", str(tmp_path / "bad.json")])
    assert "bad.json" in capsys.readouterr().err



def test_stiffness_table_measures_committed_policies(tmp_path, capsys):
    """The measuring path itself, on two committed policies at 10 pushes (about a minute on a CPU): each row
    is its policy, measured in its own env config (PLS_blind's walking check is the one of its own
    walking_check.json, made blind), with the numbers the earlier 2000-push table and the report's protocols
    gave for PLS; the paper's cells come from the report's tables and tolerances; --merge remakes the same
    table, and --decide compares only policies with paper numbers."""
    from vs_paper import paper
    from vs_paper.checkpoint import file_sha256

    t = _stiffness_table()
    root = Path(__file__).parents[1]
    folders = [root / "data" / "policies" / n / "seed0" for n in ("PLS", "PLS_blind")]
    out, md = tmp_path / "table.json", tmp_path / "table.md"
    assert t.main([*map(str, folders), "--trials", "10", "--json", str(out), "--markdown", str(md)]) == 0
    rows = json.loads(out.read_text())
    assert [(r["policy"], r["mode"], r["arm"], r["seed"], r["commit"]) for r in rows] == [
        ("PLS", "PLS", "control", 0, "ced7495"), ("PLS_blind", "PLS", "control", 0, "ced7495")]
    for r, f in zip(rows, folders):
        assert r["params_sha256"] == file_sha256(f / "params.npz")
        committed = json.loads((f / "walking_check.json").read_text())
        assert r["walking_check"]["passes"] and r["walking_check"]["vx_mean"] == pytest.approx(committed["vx_mean"], abs=1e-3)
        assert list(r["push"]) == [f"<{b}" for b in paper.FORCE_BINS] and r["push"]["<300"]["n_trials"] == 10
        assert 0 <= r["push"]["<300"]["n_success"] <= 10 and r["push_trials"] == 10
    pls = rows[0]
    # the committed PLS policy at the Kp floor, as the 2000-push table measured it (Kp 21.6, CoT 0.502 / 0.543 /
    # 0.571) and the sample-efficiency table's tracking errors (0.0307 / 0.0394 / 0.0443 m/s)
    assert 21.0 < sum(pls["kp_groups"]["0.5"]) / 4 < 22.2 and pls["saturate_kp"] is True
    assert [pls["cot"][k] for k in ("0.5", "0.8", "1")] == pytest.approx([0.502, 0.543, 0.571], abs=0.005)
    assert [x["tracking_error"] for x in pls["tracking"]] == pytest.approx([0.0307, 0.0394, 0.0443], abs=0.002)
    assert pls["push"]["<300"]["paper"] == 85.65 and rows[1]["push"]["<300"]["paper"] is None
    cells = t.paper_cells(rows)["control"]
    assert cells["policies"] == ["PLS", "PLS_blind"] and {c["mode"] for c in cells["cells"]} == {"PLS"}
    assert {q: n for q, (_, n) in cells["within"].items()} == {"tracking": 3, "cot": 3, "push": 5}
    assert cells["within"]["cot"][0] == 0  # 0.50 against 0.654: outside 15 %
    tracking = [c for c in cells["cells"] if c["quantity"] == "tracking"]
    assert [c["ours"] for c in tracking] == pytest.approx([x["tracking_error"] for x in pls["tracking"]])
    assert [c["paper"] for c in tracking] == list(paper.TRACKING_ERROR["PLS"])
    text = md.read_text()
    assert "| PLS_blind | control | ced7495 |" in text and "| control | PLS PLS_blind |" in text
    ours = " / ".join(f"{x['tracking_error']:.4f}" for x in pls["tracking"])
    assert f"| PLS | control | {ours} | 0.0132 / 0.0145 / 0.0191 | 0 |" in text  # the tracking table
    capsys.readouterr()
    assert t.main(["--merge", str(out), "--markdown", str(tmp_path / "merged.md")]) == 0
    assert (tmp_path / "merged.md").read_text() == text
    with pytest.raises(SystemExit):
        t.main(["--decide", str(out)])
    assert "PLS_blind has no paper numbers" in capsys.readouterr().err
    assert t.main(["--decide", str(out), "--policies", "PLS"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("control: ")
    with pytest.raises(SystemExit):
        t.main(["--decide", str(out), "--policies", "PLS", "--arms", "B"])
    assert "no row of these policies and arms" in capsys.readouterr().err

def _tables(folder, push_ours=85.0, tracking=0.03, trial_flip=0):
    import pandas as pd

    folder.mkdir()
    for name in ("push_success", "push_success_nodr"):
        pd.DataFrame([{"mode": "PLS", "force_bin": "<300", "ours": push_ours, "ci_low": 84.0, "ci_high": 86.0}]).to_csv(
            folder / f"{name}.csv", index=False)
        ok = [True] * 10
        ok[:trial_flip] = [False] * trial_flip
        pd.DataFrame({"mode": "PLS", "seed": 0, "force": [100.0 + i for i in range(10)], "angle": 0.0,
                      "success": ok}).to_csv(folder / f"{name}_trials.csv", index=False)
    for name in ("tracking", "cot"):
        pd.DataFrame([{"mode": "PLS", "speed_mps": 0.5, "ours_mean": tracking, "ours_ci_low": 0.02,
                       "ours_ci_high": 0.04}]).to_csv(folder / f"{name}.csv", index=False)
    return folder


def test_engine_check_passes_within_the_old_intervals_and_fails_outside(tmp_path, capsys):
    ec = _engine_check()
    old = _tables(tmp_path / "old")
    assert ec.main([str(old), str(_tables(tmp_path / "same", push_ours=85.9, tracking=0.039, trial_flip=1))]) == 0
    out = capsys.readouterr().out
    assert "4 of 4 values within the old interval" in out and "90.00% of 10 trials have the same outcome" in out
    assert ec.main([str(old), str(_tables(tmp_path / "off", push_ours=83.9))]) == 1
    assert "outside: push_success PLS <300, push_success_nodr PLS <300" in capsys.readouterr().out
    (tmp_path / "off" / "cot.csv").unlink()
    with pytest.raises(SystemExit) as e:
        ec.main([str(old), str(tmp_path / "off")])
    assert e.value.code == 2 and "cot.csv missing on the new side" in capsys.readouterr().err


def test_verdict_counts_bitwise_statistically_equal_and_different_files(tmp_path, monkeypatch, capsys):
    """make paper's last line: each file it writes against its commit. A changed push table within the
    old intervals, its per-trial table and its figure are statistically equal; a changed table no
    statistic covers, a figure whose tables did not change, or tables outside the intervals are different;
    other policies than committed: no verdict."""
    ec = _engine_check()
    repo = tmp_path / "repo"
    tables = repo / "figures" / "tables"
    (repo / "figures").mkdir(parents=True)
    _tables(tables)
    (tables / "stiffness_push.csv").write_text("t_s,kp\n0.02,20\n")
    (repo / "figures" / "push_boundary_polar.png").write_bytes(b"png")
    (repo / "data" / "export" / "PLS").mkdir(parents=True)
    (repo / "data" / "export" / "PLS" / "deploy.json").write_text("{}")
    (repo / "data" / "policies").mkdir()
    (repo / "data" / "policies" / "SHA256SUMS").write_text("x\n")
    scratch_repo(repo)
    monkeypatch.chdir(repo)
    n = 9  # the files above under figures/ and data/export/

    def run(*, rc):
        assert ec.main(["--verdict"]) == rc
        return capsys.readouterr().out.strip().splitlines()

    assert run(rc=0) == [f"{n} files bitwise, 0 statistically equal (engine_check), 0 different"]

    def put(**kw):  # the tables as another evaluation would write them
        other = tmp_path / f"other{len(list(tmp_path.iterdir()))}"
        _tables(other, **kw)
        for f in other.iterdir():
            shutil.copy(f, tables / f.name)

    (repo / "figures" / "push_boundary_polar.png").write_bytes(b"png, redrawn")
    assert run(rc=1)[-1] == f"{n - 1} files bitwise, 0 statistically equal (engine_check), 1 different"
    put(push_ours=85.9, trial_flip=1)  # within [84, 86], one trial of ten flipped
    (tables / "stiffness_push.csv").write_text("t_s,kp\n0.02,21\n")
    out = run(rc=1)
    assert "statistically equal: figures/push_boundary_polar.png" in out
    assert "statistically equal: figures/tables/push_success_nodr_trials.csv" in out
    assert "different: figures/tables/stiffness_push.csv" in out
    assert out[-1] == f"{n - 6} files bitwise, 5 statistically equal (engine_check), 1 different"
    (tables / "stiffness_push.csv").write_text("t_s,kp\n0.02,20\n")
    assert run(rc=0)[-1] == f"{n - 5} files bitwise, 5 statistically equal (engine_check), 0 different"
    put(push_ours=83.9, trial_flip=1)  # outside [84, 86]
    out = run(rc=1)
    assert "engine_check: push_success.csv outside the old 95 % intervals" in out
    assert out[-1] == f"{n - 5} files bitwise, 0 statistically equal (engine_check), 5 different"
    assert ec.main(["--rev", "HEAD", "figures/tables"]) == 1  # the same tables against HEAD's, as the docs use it
    assert "outside: push_success PLS <300, push_success_nodr PLS <300" in capsys.readouterr().out
    (repo / "data" / "policies" / "SHA256SUMS").write_text("y\n")
    assert run(rc=0) == ["engine_check: no verdict, data/policies differs from HEAD (1 files)"]
