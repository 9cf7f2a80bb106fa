"""Training as a detached job in a run folder (vs_paper.jobs): start, status, stop (SIGTERM checkpoints),
resume, collect; the continuation's jobs; the arms as data. Small real runs on the CPU."""
import json
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

from vs_paper import arms, jobs, paper

ROOT = Path(__file__).parents[1]
TINY = ["--set", "num_envs=4", "--set", "unroll_length=4", "--set", "num_minibatches=2", "--set", "hidden=16",
        "--set", "n_blocks=1", "--set", "num_epochs=1", "--set", "full_reset_every=0"]


def test_arms_are_data_and_their_flags():
    assert arms.flags("B", "arm") == ["--arm", "B", "reward_params.kp_limit_units=nm_per_rad", "saturate_kp=false"]
    assert arms.flags("B", "set", from_scratch=True) == ["--set", "reward_params.kp_limit_units=nm_per_rad",
                                                         "--set", "saturate_kp=false", "--set", "init_std=1.0"]
    assert arms.flags("control", "set") == [] and arms.flags("control", "arm") == ["--arm", "control"]
    with pytest.raises(ValueError, match="valid arms are control, A, B"):
        arms.overrides("C")
    r = subprocess.run([sys.executable, "-m", "vs_paper.arms", "A", "--set"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.split() == ["--set", "reward_params.kp_limit_units=nm_per_rad"]


def test_the_continuation_jobs_copy_their_policies_and_name_their_arms(tmp_path):
    args = jobs.continuation(tmp_path / "run", 1, source=ROOT / "data" / "policies")
    assert args[:10] == ["--policies", *paper.POLICIES, "--seeds", "0"]
    line = " ".join(args)
    assert "--resume --iterations 1284" in line and "--arm-policies A PLS IJS" in line
    assert ("--arm A reward_params.kp_limit_units=nm_per_rad --arm B reward_params.kp_limit_units=nm_per_rad "
            "saturate_kp=false") in line
    copied = sorted(p.parent.relative_to(tmp_path / "run" / "policies").as_posix()
                    for p in (tmp_path / "run" / "policies").glob("*/*/seed*/params.npz"))
    assert copied == sorted([f"B/{n}/seed0" for n in paper.POLICIES] + ["A/PLS/seed0", "A/IJS/seed0"])
    for job, arm, msg in ((2, None, "superseded by the authors'-code experiment"), (3, "A", "superseded"),
                          (1, "B", "arms fixed"), (4, None, "jobs")):
        with pytest.raises(ValueError, match=msg):
            jobs.continuation(tmp_path / "bad", job, arm, source=ROOT / "data" / "policies")
    with pytest.raises(FileNotFoundError, match="not in this tree: .*P20/seed0"):
        jobs.continuation(tmp_path / "bad", 1, source=tmp_path)
    assert not (tmp_path / "bad").exists()


def test_a_job_runs_detached_stops_on_sigterm_resumes_and_is_collected(tmp_path):
    """A real (tiny) train_many run: start returns at once, the job trains; stop checkpoints it mid-run;
    resume continues it to its iterations; collect packs the policies without optimizer checkpoints."""
    run = tmp_path / "run"
    job = jobs.start(run, ["--policies", "PLS", "--iterations", "100000", "--checkpoint-every", "1", *TINY],
                     commit="abc1234")
    assert job["commit"] == "abc1234" and json.loads((run / "job.json").read_text())["pid"] == job["pid"]
    with pytest.raises(RuntimeError, match="running already"):
        jobs.start(run, ["--policies", "PLS"], commit="x")
    for _ in range(600):  # until the first checkpoint (compiling on a CPU takes a while)
        if jobs.policy_folders(run) and all(v["iterations"] for v in jobs.status(run)["policies"].values()):
            break
        assert jobs.running(run), (run / "train.log").read_text()[-3000:]
        jobs.wait(run, 0.5)
    assert jobs.stop(run, timeout=300), "SIGTERM did not stop the job"
    st = jobs.status(run)
    assert not st["running"] and set(st["policies"]) == {"PLS/seed0"}
    it = st["policies"]["PLS/seed0"]["iterations"]
    assert it >= 1 and "SIGTERM: checkpointing" in (run / "train.log").read_text()
    meta = json.loads((run / "policies/PLS/seed0/meta.json").read_text())
    assert meta["commit"] == "abc1234"
    # resume to a few iterations past the stop (the saved job is "forever": give it an end)
    job = jobs.read_job(run)
    job["train_args"] = [x if x != "100000" else str(it + 2) for x in job["train_args"]]
    (run / "job.json").write_text(json.dumps(job))
    jobs.resume(run, commit="def5678")
    assert jobs.wait(run, 600)
    st = jobs.status(run)
    assert st["policies"]["PLS/seed0"]["iterations"] == it + 2, (run / "train.log").read_text()[-3000:]
    files = jobs.collect(run, tmp_path / "out", per_file=1)
    assert sorted(f.name for f in files) == ["PLS_1.tgz", "train.log"]
    names = tarfile.open(tmp_path / "out" / "PLS_1.tgz").getnames()
    assert "PLS/seed0/params.npz" in names and not any("checkpoints" in n for n in names)
    r = subprocess.run([sys.executable, "-m", "vs_paper.jobs", "status", str(run)], capture_output=True, text=True)
    assert r.returncode == 0 and "not running" in r.stdout and f"PLS/seed0: {it + 2} iterations" in r.stdout


def test_the_cli_says_what_is_wrong(tmp_path):
    r = subprocess.run([sys.executable, "-m", "vs_paper.jobs", "status", str(tmp_path / "none")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "no job was started" in r.stderr
    r = subprocess.run([sys.executable, "-m", "vs_paper.jobs", "continue", str(tmp_path / "r"), "--job", "2"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1 and "superseded" in r.stderr


def test_the_collected_log_keeps_its_start_and_end_without_the_progress_updates():
    bar = b"".join(b"\rtrain 2 policies: %d/765 [sps=440k]" % i for i in range(765))
    log = b"== 2026-12-24 the command\ncompiling\n" + bar + b"\nSIGTERM: checkpointing\n"
    out = jobs.condensed_log(log)
    assert out == b"== 2026-12-24 the command\ncompiling\ntrain 2 policies: 764/765 [sps=440k]\nSIGTERM: checkpointing\n"
    # over the limit: the first program's start and the last lines survive, the gap says its size
    big = b"== first program\n" + b"".join(b"line %06d\n" % i for i in range(50_000)) + b"== the end\n"
    out = jobs.condensed_log(big, limit=20_000)
    assert len(out) <= 20_000 and out.startswith(b"== first program\nline 000000\n") and out.endswith(b"== the end\n")
    left = int(out.split(b"[... ")[1].split(b" bytes")[0])
    kept = out.replace(out[out.index(b"\n[... "):out.index(b"here ...]\n") + 10], b"\n")
    assert len(kept) + left == len(big)  # the gap is exactly what is missing
    assert b"line 049999\n" in out and b"\nline 02" not in out
