"""The steps the notebooks run: each reads policies, runs a protocol and writes tables and figures.

Kept here (not in the notebooks) so that the notebooks, ``make paper`` and the tests share one code
path. Every function takes the policy root and output folder, so the smoke pipeline in ``make test``
writes into ``out/smoke/`` and leaves the committed ``figures/`` alone.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
# plain text bars on stderr: in a kernel tqdm.auto wants ipywidgets (not in the lock) and warns without them;
# make paper shows the notebooks' stderr on the console as it comes (scripts/run_notebook.py)
from tqdm.std import tqdm

from vs_paper import evaluate, go2, outputs, paper, plots, policies, protocol_jobs, stiffness, worker_pool
from vs_paper.provenance import provenance
from vs_paper.tables import push_success_table, round_speeds, speed_table, write_table

def show_figures(figures_dir, *names: str) -> list[Path]:
    """Display ``figures_dir/<name>.png`` inline (in a notebook; outside IPython nothing is drawn), so the
    executed notebooks in ``figures/notebooks/`` show the figures they wrote. Returns the paths shown; a
    missing figure is named in a printed line instead (its step printed why it made none)."""
    shown = []
    for name in names:
        path = Path(figures_dir) / f"{name}.png"
        if not path.is_file():
            print(f"No figure {path} to show.")
            continue
        try:
            from IPython.display import Image, display

            display(Image(filename=str(path)))
        except ImportError:  # plain Python: the file is the figure
            pass
        shown.append(path)
    return shown


def _policies(policy_root, modes):
    found = policies.find_policies(policy_root, modes)
    msg = policies.missing_policies_message(found, modes, policy_root)
    if msg:
        print(msg)
    return found


def train_policy(mode: str, env_config, train_config, out=None, resume: bool = True,
                 policy_root=outputs.POLICY_ROOT, figures_dir=outputs.FIGURES, override=(), policy=None):
    """Train one mode with the configs of :func:`vs_paper.run_config.configs_from` (``policy``: its
    PolicySettings, the defaults' without a mode) into ``out`` (default ``policy_root/<mode>[_blind]/seed<seed>``)
    and plot its curve. Returns (TrainResult, policy_dir). ``resume`` and ``override``: as
    :func:`vs_paper.training.trainer.train`."""
    from vs_paper.policy_settings import PolicySettings
    from vs_paper.training.trainer import train

    seed = train_config.seed
    own = dataclasses.replace(policy or PolicySettings(), mode=mode)
    name = own.name
    out = Path(out) if out else Path(policy_root) / name / f"seed{seed}"
    res = train(own, env_config, train_config, out_dir=out, resume=resume and Path(out, "params.npz").exists(),
                override=override)
    df = read_metrics_frame(out)
    plots.learning_curves({f"{name}/seed{seed}": df}, Path(figures_dir) / f"learning_curve_{name}",
                          note=provenance(f"[{seed}]", extra=f"{res.env_steps:,} env steps, {res.wall_s:.0f} s"))
    return res, out


def read_metrics_frame(policy_dir) -> pd.DataFrame:
    """``policy_dir/metrics.csv`` as a frame, after :func:`vs_paper.metrics.read_metrics` has checked
    it (a malformed file is a ValueError naming the file and line, not a plot of garbage)."""
    from vs_paper import metrics

    metrics.read_metrics(policy_dir)
    return pd.read_csv(Path(policy_dir) / "metrics.csv")


def learning_curves(policy_root=outputs.POLICY_ROOT, out_dir=outputs.FIGURES, modes=paper.POLICIES):
    """figures/learning_curves.{png,pdf} from every committed policy's metrics.csv."""
    found = policies.find_policies(policy_root, modes)
    metrics = {f"{m}/{d.name}": read_metrics_frame(d) for m, dirs in found.items() for d in dirs
               if (d / "metrics.csv").is_file()}
    if not metrics:
        print(policies.missing_policies_message(found, modes, policy_root))
        return None
    # provenance from the policies themselves (no drawing date): unchanged policies give an unchanged figure
    return plots.learning_curves(metrics, Path(out_dir) / "learning_curves", policies.training_note(found))


def tracking_and_cot(policy_root=outputs.POLICY_ROOT, out_dir=outputs.FIGURES, modes=paper.MODES, seconds=8.0,
                     workers=None):
    """Heading test for every policy → tables tracking.csv, cot.csv (+ raw) and the tracking figure.

    ``workers``: processes for the policies' runs (default :func:`vs_paper.worker_pool.default_workers`)."""
    out_dir = Path(out_dir)
    found = _policies(policy_root, modes)
    raw, headings = [], []
    labels = [mode for mode, dirs in found.items() for _ in dirs]
    jobs = [(protocol_jobs.tracking, d, seconds) for dirs in found.values() for d in dirs]
    for mode, (seed, rows) in zip(labels, worker_pool.run_jobs(jobs, workers, "tracking", unit="policies")):
        for r in rows:
            # per-heading values, where evaluate.tracking returns them, carry the claims' statistics
            per_h = {k: r.pop(k) for k in ("heading_tracking_error", "heading_cot") if k in r}
            raw.append({"mode": mode, "seed": seed, **r})
            if len(per_h) == 2:
                n_h = len(per_h["heading_cot"])
                headings += [{"mode": mode, "seed": seed, "speed_mps": r["speed_mps"],
                              "heading_deg": 360.0 * h / n_h, "tracking_error": e, "cot": c}
                             for h, (e, c) in enumerate(zip(per_h["heading_tracking_error"], per_h["heading_cot"]))]
    if not raw:
        return None
    raw = round_speeds(pd.DataFrame(raw))
    n_seeds = raw.groupby("mode")["seed"].nunique().to_dict()
    note = provenance(n_seeds, "8 headings x 1 run (DR off, deterministic)", f"{seconds:g} s per heading")
    tables = out_dir / "tables"
    write_table(raw, "tracking_raw", note, tables)
    if headings:
        write_table(pd.DataFrame(headings), "tracking_headings", note, tables)
    tr = speed_table(raw, "tracking_error", paper.TRACKING_ERROR)
    ct = speed_table(raw, "cot", paper.COT)
    note = write_table(tr, "tracking", note, tables)
    write_table(ct, "cot", note, tables)
    plots.tracking_error(tr, out_dir / "tracking_error", note)
    return tr, ct  # the CoT figure is notebook 04's (cot_from_tracking)


def slow_commands(policy_root=outputs.POLICY_ROOT, out_dir=outputs.FIGURES, modes=paper.POLICIES,
                  segment_s=evaluate.SLOW_SEGMENT_S, workers=None) -> pd.DataFrame | None:
    """The slow-command protocol (docs/model.md §10.8) for every policy → tables ``slow_commands_runs.csv``
    (one row per policy and run: what was commanded, whether and when it fell) and ``slow_commands.csv``
    (one row per policy: falls per kind of run and the slowest safe speed and turning rate, as
    :func:`vs_paper.evaluate.slow_summary` gives them; the gate of ``hardware_ready``). Returns the latter.
    ``segment_s`` [s]: each of the runs' segments; ``workers``: as :func:`tracking_and_cot`."""
    out_dir = Path(out_dir)
    found = _policies(policy_root, modes)
    labels = [(mode, d) for mode, dirs in found.items() for d in dirs]
    if not labels:
        return None
    done = worker_pool.run_jobs([(protocol_jobs.slow_commands, d, segment_s) for _, d in labels], workers,
                                "slow commands", unit="policies")
    runs, per_policy = [], []
    for (mode, d), rows in zip(labels, done):
        seed = int(d.name.removeprefix("seed"))
        runs += [{"mode": mode, "seed": seed, **{k: v for k, v in r.items() if k != "fall_command"}} for r in rows]
        sm = evaluate.slow_summary(rows)
        per_policy.append({"mode": mode, "seed": seed, "runs": sm["runs"], "falls": sm["falls"],
                           **{f"falls_{k}": sm["falls_by_kind"][k] for k in evaluate.SLOW_KINDS},
                           **{f"runs_{k}": sm["runs_by_kind"][k] for k in evaluate.SLOW_KINDS},
                           "safe_speed_mps": sm["safe_speed_mps"], "safe_yaw_rate": sm["safe_yaw_rate"],
                           "passes": sm["passes"]})
    n_seeds = {m: len(dirs) for m, dirs in found.items()}
    steps = evaluate.SLOW_SEGMENTS * max(1, int(round(segment_s / go2.CTRL_DT)))
    note = provenance(n_seeds, f"{len(done[0])} runs per policy (DR off, deterministic)",
                      f"{steps * go2.CTRL_DT:g} s per run in {evaluate.SLOW_SEGMENTS} segments")
    tables = out_dir / "tables"
    note = write_table(pd.DataFrame(runs), "slow_commands_runs", note, tables)
    table = pd.DataFrame(per_policy)
    write_table(table, "slow_commands", note, tables)
    return table


def cot_from_tracking(out_dir=outputs.FIGURES):
    """Redraw the CoT figure from the tables the tracking step wrote (no simulation)."""
    tables = Path(out_dir) / "tables"
    p = tables / "cot.csv"
    if not p.is_file():
        raise FileNotFoundError(f"{p} missing: run notebooks/02_tracking.py first (make paper does)")
    ct = pd.read_csv(p)
    note = json.loads((tables / "cot.meta.json").read_text())["provenance"]
    plots.cot(ct, Path(out_dir) / "cot", note)
    return ct


def _pooled(results: list) -> dict:
    """One mode's narrow-DR trials of all its seeds, in seed (job) order, as the boundary is fitted to them."""
    return {k: np.concatenate([t[k] for t in results]) for k in ("force", "angle", "success")}


def _boundary_fitter(labels: list, fitted: dict, first: int = 0):
    """``on_done`` of the push step's jobs: a mode's push boundary is fitted (into ``fitted``) as soon as the
    last of its narrow-DR jobs is in, in this process while the workers run the other jobs, instead of all
    six after the last job (≈ 20 s on one core, the other idle). ``labels``: ``(dr, mode, seed)`` per trial
    job; the trial jobs are jobs ``first, first + 1, ...`` of the step (the others are not trials)."""
    wanted = {}
    for i, (dr, mode, _) in enumerate(labels):
        if dr:
            wanted.setdefault(mode, []).append(i)
    got = {}

    def on_done(i, result):
        i -= first
        if not 0 <= i < len(labels) or not labels[i][0]:
            return
        got[i] = result
        mode = labels[i][1]
        if all(j in got for j in wanted[mode]):
            fitted[mode] = evaluate.push_boundary(_pooled([got.pop(j) for j in wanted[mode]]))

    return on_done


def push(policy_root=outputs.POLICY_ROOT, out_dir=outputs.FIGURES, modes=paper.MODES, n_trials=2000, batch=1000,
         trace_modes=paper.STIFFNESS_TRACE_MODES, workers=None, recording: dict | None = None):
    """Push tables (narrow DR and DR off), the SVM boundary figure and the stiffness-over-time figure.

    ``workers``: processes for the trials and traces (default :func:`vs_paper.worker_pool.default_workers`);
    the results are those of one process. ``recording``: :func:`record_push`'s keyword arguments (``{}`` for its
    defaults) to render the push recording too, as the first job: beside the trials on two or more
    workers, so that no core waits for it after them; None: no recording."""
    out_dir = Path(out_dir)
    tables = out_dir / "tables"
    workers = worker_pool.default_workers() if workers is None else int(workers)
    found = _policies(policy_root, modes)
    if not found:
        return None
    rec = None if recording is None else _push_recording_args(policy_root, out_dir, modes, **recording, found=found)
    # narrow-DR and DR-off jobs alternate, so that the first jobs of two processes need different programs
    # (each is compiled by one process, the others load it: vs_paper.shared_jit); the short traces come
    # last, for the load balance
    labels = [(dr, mode, int(d.name.removeprefix("seed"))) for mode, dirs in found.items() for d in dirs
              for dr in (True, False)]
    jobs = [(protocol_jobs.push_trials, d, n_trials, dr, batch) for dirs in found.values() for d in dirs
            for dr in (True, False)]
    traced = [mode for mode in trace_modes if mode in found]
    # a recording that fails (e.g. its renderer) comes back as its exception, raised once the trials are written
    first = [] if rec is None else [(worker_pool.failure_kept, protocol_jobs.push_recording_beside if workers > 1
                                     else protocol_jobs.push_recording, *rec)]
    fitted = {}
    done = worker_pool.run_jobs(first + jobs + [(protocol_jobs.stiffness_trace, found[m][0]) for m in traced], workers,
                                "push trials and traces" + (" and the recording" if first else ""),
                                weights=[0] * len(first) + [n_trials] * len(jobs) + [0] * len(traced), unit="trials",
                                on_done=_boundary_fitter(labels, fitted, first=len(first)))
    recorded, done = done[:len(first)], done[len(first):]
    trials, seeds = {True: {}, False: {}}, {True: {}, False: {}}
    for (dr, mode, seed), t in zip(labels, done):
        trials[dr].setdefault(mode, []).append(t)
        seeds[dr].setdefault(mode, []).append(seed)
    traces = dict(zip(traced, done[len(jobs):]))
    n_seeds = {m: len(v) for m, v in trials[True].items()}
    for dr, name in ((True, "push_success"), (False, "push_success_nodr")):
        note = provenance(n_seeds, f"{n_trials} per mode and seed",
                                 "narrow DR (docs/model.md §10.2)" if dr else "DR off")
        write_table(push_success_table(trials[dr]), name, note, tables)
        # the seed of each policy folder, not its position: the report leaves out a failed run by its seed
        raw = pd.concat([pd.DataFrame({"mode": m, "seed": s, **t}) for m, ts in trials[dr].items()
                         for s, t in zip(seeds[dr][m], ts)])
        write_table(raw, name + "_trials", note, tables)
    pooled = {m: _pooled(ts) for m, ts in trials[True].items()}
    bounds = {m: fitted[m] for m in pooled}  # in mode order, as fitted while the jobs ran
    note = provenance(n_seeds, f"{n_trials} per mode and seed", "narrow DR; RBF-SVM C=0.4 gamma=0.1, 90 % contour")
    bdf = pd.DataFrame([{"mode": m, "angle_rad": a, "force_n": r} for m, (th, rr) in bounds.items()
                        for a, r in zip(th, rr)])
    note = write_table(bdf, "push_boundary", note, tables)
    plots.push_boundaries(pooled, bounds, out_dir / "push_boundary_polar", note)
    if traces:
        note = provenance(1, 1, "190 N at 225 deg for 0.1 s at t = 3 s, DR off, seed-0 policies")
        tdf = pd.DataFrame([{"mode": m, "t_s": t, **{f"kp_{leg}_hip": tr["kp"][i, 3 * j] for j, leg in enumerate(go2.LEGS)}}
                            for m, tr in traces.items() for i, t in enumerate(tr["t"])])
        note = write_table(tdf, "stiffness_push", note, tables)
        plots.stiffness_push(traces, out_dir / "stiffness_push", note=note)
    for failed in recorded:
        if isinstance(failed, BaseException):
            raise RuntimeError(f"the push recording {rec[1]} failed; the push tables and figures are written "
                               f"(their trials are kept): {failed!r}\n{getattr(failed, 'job_traceback', '')}") from failed
    return trials, traces


def sim2real(policy_root=outputs.POLICY_ROOT, out_dir=outputs.FIGURES, export_root=Path("data/export"),
             modes=paper.POLICIES, seconds=8.0, scenarios=None, video=True, video_seconds=4.0):
    """Export every mode's first seed (seed 0) to ONNX + deploy.json under ``export_root`` (the hardware
    artifact), the other seeds to a scratch folder, run the sim2sim scenarios and the payload rollouts
    for every seed, write their tables (one row per mode, seed, scenario / joint group), the payload
    figure and the video (``video_seconds`` [s] of the rough scenario)."""
    from vs_paper import export, sim2sim

    out_dir, export_root = Path(out_dir), Path(export_root)
    found = _policies(policy_root, modes)
    no_seed0 = [f"{Path(policy_root) / m / 'seed0'} (found: {', '.join(d.name for d in dirs)})"
                for m, dirs in found.items() if dirs[0].name != "seed0"]
    if no_seed0:  # the hardware export is seed 0's: another seed in its place would go unnoticed
        raise policies.PolicyFilesError("the export of each mode is made from its seed 0, which is missing: "
                                      + "; ".join(no_seed0))
    scenarios = scenarios or sim2sim.SCENARIOS
    rows, pay, blind = [], [], []
    with tempfile.TemporaryDirectory() as scratch:
        jobs = [(mode, d.name == "seed0", d) for mode, dirs in found.items() for d in dirs]
        for mode, first, d in tqdm(jobs, desc="export + sim2sim", unit="policies", file=sys.stderr, bar_format=worker_pool.BAR):
            seed = int(d.name.removeprefix("seed"))
            dest = export_root / mode if first else Path(scratch) / mode / d.name
            deployed = export.export_policy(d, dest)
            if first and deployed["observation"]["blind"]:
                blind.append(dest)
            runs = {sc: sim2sim.run(dest, sc, seconds=seconds) for sc in scenarios}
            for sc, r in runs.items():
                rows.append({"mode": mode, "seed": seed, "scenario": sc, "falls": int(r["fell"]), "trials": 1,
                             "fall_time_s": r["fall_time"], "tracking_error": r["tracking_error"]})
            if stiffness.get_mode(deployed["mode"]).variable:
                # the same (deterministic) rollouts as the scenarios' where those ran, not a second copy
                r0, r5 = (runs[sc] if sc in runs else sim2sim.run(dest, sc, seconds=seconds) for sc in ("flat", "payload"))
                skip = min(50, len(r0["kp"]) // 2, len(r5["kp"]) // 2)  # leave out the 1 s start transient
                k0, k5 = r0["kp"][skip:].mean(axis=0), r5["kp"][skip:].mean(axis=0)
                for g, name in enumerate(go2.JOINT_GROUPS):
                    pay.append({"mode": mode, "seed": seed, "group": name, "kp_0kg": float(k0[g::3].mean()),
                                "kp_5kg": float(k5[g::3].mean()), "fell_0kg": r0["fell"], "fell_5kg": r5["fell"]})
    if not rows:
        return None
    tables = out_dir / "tables"
    n_seeds = {m: len(dirs) for m, dirs in found.items()}
    note = provenance(n_seeds, "1 per mode, seed and scenario",
                             "plain MuJoCo (C), ONNX via onnxruntime, 0.5 m/s forward command")
    write_table(pd.DataFrame(rows), "sim2sim", note, tables)
    if pay:
        df = pd.DataFrame(pay)
        note = write_table(df, "payload_stiffness", note, tables)
        plots.payload_stiffness(df, out_dir / "payload_stiffness", note)
    if video:
        # the hardware export (blind) if there is one
        render_video((blind or [export_root / next(iter(found))])[0], out_dir / "rollout.gif", seconds=video_seconds)
    return pd.DataFrame(rows)


def render_video(deploy_dir, path, scenario: str = "rough", seconds: float = 4.0) -> Path | None:
    """A short GIF of a sim2sim rollout, or a printed reason when no offscreen GL context exists."""
    from vs_paper import sim2sim

    try:
        frames = sim2sim.run(deploy_dir, scenario, seconds=seconds, render=(320, 240))["frames"]
    except Exception as e:  # noqa: BLE001 - no GL: say so and go on
        print(f"No video: offscreen rendering is unavailable here ({type(e).__name__}: {e}). "
              "Set MUJOCO_GL=egl (GPU) or MUJOCO_GL=osmesa (CPU, needs libosmesa) to enable it.")
        return None
    from PIL import Image

    imgs = [Image.fromarray(f) for f in frames]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=40, loop=0)
    return path


def record_push(policy_root=outputs.POLICY_ROOT, out_dir=outputs.FIGURES, modes=paper.MODES, force: float = 200.0,
               angle_deg: float = 225.0, push_time: float = 3.0, before: float = 2.0, after: float = 3.0,
               speed: float = 0.3, every: int = 2) -> Path | None:
    """``out_dir/push_clips.gif``: every seed-0 policy taking the same push, side by side (docs/model.md §10.6).

    ``force`` [N] toward world angle ``angle_deg`` (225° as in §10.4: backward and to the robot's right)
    for 0.1 s at ``push_time`` [s], walking at ``speed`` [m/s], DR off, in the MJX evaluation env; the recording runs from
    ``before`` s before the push to ``after`` s after it, one frame per ``every`` control steps. Returns
    the path, or None (with the reason printed) when no policy or no offscreen GL context exists.
    :func:`push` renders it beside its trials instead, given these arguments as ``recording``.
    """
    args = _push_recording_args(policy_root, out_dir, modes, force, angle_deg, push_time, before, after, speed, every)
    if args is None:
        return None
    bar = tqdm(total=len(args[0]), desc="push recording", unit="modes", file=sys.stderr, bar_format=worker_pool.BAR)
    try:
        return protocol_jobs.push_recording(*args, progress=lambda mode: bar.update())
    finally:
        bar.close()


def _push_recording_args(policy_root, out_dir, modes, force: float = 200.0, angle_deg: float = 225.0,
                         push_time: float = 3.0, before: float = 2.0, after: float = 3.0, speed: float = 0.3,
                         every: int = 2, found: dict | None = None) -> tuple | None:
    """:func:`record_push`'s arguments checked, as :func:`vs_paper.protocol_jobs.push_recording` takes them
    (the seed-0 policy folder of each mode found, the GIF's path, the rest as given), or None (the reason
    printed) where no offscreen GL context or no policy exists. ``found``: the policies of ``modes`` where
    the caller has looked for them already."""
    from vs_paper import recordings

    modes = recordings.check_modes(modes, policy_root)
    if not (np.isfinite(force) and force > 0 and np.isfinite(angle_deg)):  # before minutes of simulation
        raise ValueError(f"force={force!r} N, angle_deg={angle_deg!r}: want a finite force > 0 and a finite angle")
    if not (0 <= before <= push_time and after > 0 and speed >= 0):
        raise ValueError(f"before={before}, push_time={push_time}, after={after} s, speed={speed} m/s: "
                         "want 0 <= before <= push_time, after > 0, speed >= 0")
    problem = recordings.gl_problem()
    if problem:
        print(f"No push recording: {problem}.")
        return None
    found = _policies(policy_root, modes) if found is None else found
    if not found:
        return None
    return ({mode: dirs[0] for mode, dirs in found.items()}, Path(out_dir) / "push_clips.gif", force, angle_deg,
            push_time, before, after, speed, every)
