"""Figures: each function draws one of the paper's figures (ours beside the paper's numbers where it
has them) and writes PNG + PDF with a provenance footnote.

Files are rewritten only when their bytes change (the PDF carries no creation date), so a figure made
from unchanged numbers and an unchanged provenance line stays as it is in git.
"""
from __future__ import annotations

import io
import math
import textwrap
import zlib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: figures are files here, never windows
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from vs_paper import go2, paper
from vs_paper.outputs import write_if_changed
from vs_paper.policies import split_policy_name
from vs_paper.tables import round_speeds

#: colours of modes not in :data:`vs_paper.paper.COLORS` (a grouping of one's own), picked by name so they stay put
OTHER_COLORS = ("#ff7f0e", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#aec7e8", "#98df8a", "#c5b0d5")


def color(mode: str) -> str:
    """The colour of ``mode`` (or policy name) in every figure: :data:`vs_paper.paper.COLORS`, else one of
    :data:`OTHER_COLORS` by a hash of the name (the same in every figure and run)."""
    if mode in paper.COLORS:
        return paper.COLORS[mode]
    return OTHER_COLORS[zlib.crc32(mode.encode()) % len(OTHER_COLORS)]


def save(fig, path: str | Path, note: str = "") -> list[Path]:
    """Save ``fig`` as ``path``.png and .pdf with ``note`` as a footnote wrapped to the figure's width."""
    path = Path(path)
    if note:
        width = max(40, int(fig.get_figwidth() * 22))  # ~22 characters of 6-pt text per inch
        fig.text(0.01, -0.02, textwrap.fill(note, width), fontsize=6, color="0.35", ha="left", va="top")
    out = []
    for ext in (".png", ".pdf"):
        p = path.with_suffix(ext)
        buf = io.BytesIO()
        # no CreationDate: the same figure gives the same bytes, so unchanged figures stay unchanged in git
        fig.savefig(buf, format=ext[1:], dpi=150, bbox_inches="tight",
                    metadata={"CreationDate": None} if ext == ".pdf" else None)
        write_if_changed(p, buf.getvalue())
        out.append(p)
    plt.close(fig)
    return out


#: why the learning curves have teeth (kept next to the figure, in its footnote)
SAWTOOTH_NOTE = ("The sawtooth every 50 iterations is not noise: as in the authors' loop, all envs are fully "
                 "reset every 50 iterations (TrainConfig.full_reset_every), so episodes restart from standstill "
                 "and episode return/length drop, then recover. Lines: 10-iteration rolling mean.")


def learning_curves(metrics: dict[str, pd.DataFrame], path, note: str = ""):
    """Episode return, reward per step and velocity error against env steps.

    ``metrics``: ``{"<policy>/seed<N>": metrics.csv frame}``. A policy with one seed is one line; with
    several, the line is the mean over seeds (at the iterations all of them reached) and the band
    spans the lowest to the highest seed. Curves are 10-iteration rolling means. The footnote explains
    the periodic full-reset sawtooth (:data:`SAWTOOTH_NOTE`).
    """
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    groups: dict[str, list] = {}
    for name, df in metrics.items():
        groups.setdefault(name.split("/")[0], []).append((name, df))
    def sm(s):
        return s.rolling(10, min_periods=1).mean()
    cols = ("episode_return", "reward_per_step", "vel_error")
    for policy, runs in groups.items():
        c = color(policy)
        if len(runs) == 1:
            name, df = runs[0]
            x = df["env_steps"] / 1e6
            for ax, col in zip(axes, cols):
                ax.plot(x, sm(df[col]), label=name if col == cols[0] else None, color=c)
            continue
        # several seeds: align on iteration (the same env steps per iteration), keep the common ones
        frames = [df.set_index("iteration") for _, df in runs]
        common = sorted(set.intersection(*(set(f.index) for f in frames)))
        x = frames[0].loc[common, "env_steps"] / 1e6
        for ax, col in zip(axes, cols):
            ys = np.stack([sm(f.loc[common, col]).to_numpy() for f in frames])
            ax.fill_between(x, ys.min(axis=0), ys.max(axis=0), color=c, alpha=0.2, lw=0)
            ax.plot(x, ys.mean(axis=0), color=c, label=f"{policy} ({len(runs)} seeds)" if col == cols[0] else None)
    for ax, t in zip(axes, ("episode return", "reward per step", "‖cmd_xy − v_xy‖ [m/s]")):
        ax.set_xlabel("env steps [M]")
        ax.set_title(t)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    band = (" Several seeds: the line is their mean, the band spans the lowest to the highest seed, on the "
            "iterations all of them reached." if any(len(r) > 1 for r in groups.values()) else "")
    return save(fig, path, SAWTOOTH_NOTE + band + (" | " + note if note else ""))


def preset_curves(runs: dict[tuple[str, str], pd.DataFrame], path, note: str = ""):
    """Training curves of runs under different presets side by side: velocity error, episode length and the
    mean action std against env steps. ``runs``: ``{(preset, policy): metrics.csv frame}``; a policy keeps its
    colour, a preset its line style (the first solid, the next dashed, ...). Episode return is left out: the
    presets weigh the reward terms differently, so their returns are not comparable."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    styles = {}

    def sm(s):
        return s.rolling(10, min_periods=1).mean()

    cols = ("vel_error", "episode_length", "std")
    for (preset, policy), df in runs.items():
        ls = styles.setdefault(preset, ("-", "--", ":", "-.")[len(styles) % 4])
        x = df["env_steps"] / 1e6
        for ax, col in zip(axes, cols):
            ax.plot(x, sm(df[col]), ls=ls, color=color(policy), label=f"{policy} {preset}" if col == cols[0] else None)
    for ax, t in zip(axes, ("‖cmd_xy − v_xy‖ [m/s]", "episode length [steps]", "action std (mean over dims)")):
        ax.set_xlabel("env steps [M]")
        ax.set_title(t)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    return save(fig, path, SAWTOOTH_NOTE + (" | " + note if note else ""))


def _bars(df: pd.DataFrame, ylabel: str, path, note: str, paper_values: dict):
    """Left: the paper's bars for the modes it has numbers for; right: ours (mean over seeds, error bar:
    the 95 % t interval over seeds where there are several, its lower end cut at 0 since both quantities
    are ≥ 0) for every mode we have, the paper's six first, then others (a grouping of one's own)."""
    speeds = list(paper.SPEEDS)
    df = round_speeds(df)  # float32 speeds (0.800000011920929) must find the 0.8 slot
    modes = list(paper.MODES) + [m for m in dict.fromkeys(df["mode"]) if m not in paper.MODES]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4), sharey=True)
    w = 0.8 / len(modes)
    for i, m in enumerate(modes):
        if m in paper_values:
            axes[0].bar(np.arange(3) + i * w, paper_values[m], w, label=m, color=color(m))
        g = df[df["mode"] == m].set_index("speed_mps").reindex(speeds)
        if g["ours_mean"].notna().any():
            if "ours_ci_low" in g:  # 95 % t interval over seeds (none for one seed), cut at 0: both are ≥ 0
                yerr = np.stack([(g["ours_mean"] - g["ours_ci_low"].clip(lower=0)).fillna(0).values,
                                 (g["ours_ci_high"] - g["ours_mean"]).fillna(0).values])
            else:
                yerr = g["ours_sd"].fillna(0).values
            axes[1].bar(np.arange(3) + i * w, g["ours_mean"].values, w, yerr=yerr, label=m, color=color(m))
    missing = [m for m in paper.MODES if m not in set(df["mode"])]
    several = "n_seeds" in df and (df["n_seeds"] > 1).any()
    ours = "ours" + (": mean over seeds, 95 % t interval (cut at 0)" if several else "")
    for ax, title in ((axes[0], "paper"), (axes[1], ours + (f" (no policy yet: {', '.join(missing)})" if missing else ""))):
        ax.set_xticks(np.arange(3) + w * (len(modes) - 1) / 2, [f"{s:g} m/s" for s in speeds])
        ax.set_title(title, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[1].set_xlim(axes[0].get_xlim())
    axes[0].set_ylabel(ylabel)
    axes[0].legend(fontsize=7, ncol=3)
    if len(modes) > len(paper.MODES):  # modes the paper has no numbers for: their legend is on our side
        axes[1].legend(fontsize=7, ncol=3)
    return save(fig, path, note)


def tracking_error(df: pd.DataFrame, path, note: str = ""):
    """Paper Fig. combined_speed_tracking: mean tracking error by speed, paper vs ours."""
    return _bars(df, "mean tracking error [m/s]", path, note, paper.TRACKING_ERROR)


def cot(df: pd.DataFrame, path, note: str = ""):
    """Paper Fig. cot: cost of transport by speed, paper vs ours."""
    return _bars(df, "cost of transport", path, note, paper.COT)


def push_boundaries(trials: dict[str, dict], boundaries: dict[str, tuple], path, note: str = ""):
    """Paper Fig. comparison_force_push: per-mode success scatter and the 90 % SVM boundary, polar.

    Radius = push force [N] (trials with F ≥ 50 N, as the paper plots), angle = push direction.
    """
    modes = list(trials)
    n = len(modes)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = plt.figure(figsize=(3.6 * cols, 3.6 * rows + 0.9))
    for i, m in enumerate(modes):
        ax = fig.add_subplot(rows, cols, i + 1, projection="polar")
        t = trials[m]
        keep = t["force"] >= 50
        ok = t["success"] & keep
        bad = ~t["success"] & keep
        ax.scatter(t["angle"][ok], t["force"][ok], s=3, c="tab:green", alpha=0.4, lw=0)
        ax.scatter(t["angle"][bad], t["force"][bad], s=4, c="tab:red", alpha=0.7, lw=0)
        th, r = boundaries[m]
        ax.plot(th, r, color="k", lw=1.8, label="90 % recovery")
        for other in paper.FIXED_MODES:
            if other in boundaries and other != m:
                ax.plot(*boundaries[other], color=color(other), lw=1, ls="--", label=f"{other} 90 %")
        ax.set_title(m, color=color(m), fontsize=10)
        ax.set_rlim(0, 300)
        ax.set_rticks([100, 200, 300], labels=["100 N", "200 N", "300 N"])  # the radius is a force
        ax.set_rlabel_position(67.5)
        ax.tick_params(labelsize=6)
        if i == 0:
            ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(-0.15, 1.12), frameon=False)
    fig.suptitle("push recovery: radius = force [N], angle = push direction (0° = walking direction)\n"
                 "green: recovered, red: fell", fontsize=9)
    fig.tight_layout()
    return save(fig, path, note)


def stiffness_push(traces: dict[str, dict], path, push_t: float = 3.0, note: str = ""):
    """Paper Fig. push_test_stiff: commanded Kp per leg (joint j = 3·leg) around a 190 N push at 225°."""
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.2), sharey=True)
    for leg, ax in enumerate(axes):
        for m, tr in traces.items():
            lab = m + (f" (fell at {tr['fall_time']:.2f} s)" if tr["fell"] else "")
            ax.plot(tr["t"], tr["kp"][:, 3 * leg], label=lab, color=color(m), lw=1.2)
        ax.axvspan(push_t, push_t + 0.1, color="orange", alpha=0.3)
        ax.set_title(f"{go2.LEGS[leg]} leg (hip joint)")
        ax.set_xlabel("t [s]")
        ax.set_xlim(push_t - 1.0, push_t + 1.5)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("Kp [N·m/rad]")
    axes[0].legend(fontsize=6)
    return save(fig, path, note)


def payload_stiffness(df: pd.DataFrame, path, note: str = ""):
    """Mean commanded Kp per joint group with 0 vs 5 kg payload, per variable-stiffness mode.

    With a ``seed`` column and several seeds a bar is the mean over seeds and each seed is a dot on it."""
    modes = list(dict.fromkeys(df["mode"]))
    if "seed" not in df:
        df = df.assign(seed=0)
    fig, axes = plt.subplots(1, len(modes), figsize=(3.2 * len(modes), 3.2), sharey=True, squeeze=False)
    for ax, m in zip(axes[0], modes):
        g = df[df["mode"] == m]
        groups = list(dict.fromkeys(g["group"]))
        mean = g.groupby("group", sort=False)[["kp_0kg", "kp_5kg"]].mean().reindex(groups)
        x = np.arange(len(groups))
        ax.bar(x - 0.2, mean["kp_0kg"], 0.4, label="0 kg", color="0.6")
        ax.bar(x + 0.2, mean["kp_5kg"], 0.4, label="+5 kg", color=color(split_policy_name(m)[0]))
        if g["seed"].nunique() > 1:
            xi = g["group"].map({n: i for i, n in enumerate(groups)}).to_numpy()
            ax.scatter(xi - 0.2, g["kp_0kg"], s=8, color="k", zorder=3, label="one seed")
            ax.scatter(xi + 0.2, g["kp_5kg"], s=8, color="k", zorder=3)
        ax.set_xticks(x, groups, rotation=45, fontsize=7)
        ax.set_title(m + (f" ({g['seed'].nunique()} seeds)" if g["seed"].nunique() > 1 else ""))
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("mean commanded Kp [N·m/rad]")
    axes[0][0].legend(fontsize=7)
    return save(fig, path, note)
