"""Where a result comes from: the code's commit, the device, and the one-line provenance stamp that
every table and figure of figures/ carries (and meta.json records for a trained policy)."""
from __future__ import annotations

import os
import platform
import re
import subprocess
import time
from pathlib import Path


def git_commit() -> str:
    """Short commit of the code, ``+dirty`` if tracked code differs from it. ``VS_PAPER_COMMIT`` overrides
    (a copy of the tree without ``.git``, e.g. on a GPU machine: pass the commit the copy was made from)."""
    if os.environ.get("VS_PAPER_COMMIT"):
        return os.environ["VS_PAPER_COMMIT"]
    try:
        root = Path(__file__).resolve().parent.parent
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5)
        # generated outputs (figures, exports) don't make the code dirty: make paper rewrites them as it runs
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!figures",
                                ":!data/export"], cwd=root, capture_output=True, text=True, timeout=5).stdout.strip()
        return (out.stdout.strip() or "unknown") + ("+dirty" if dirty else "")
    except (OSError, ValueError, subprocess.SubprocessError):  # no git here, or not a checkout
        return "unknown"


def short_commit(commit: str) -> str:
    """``commit`` as shown in tables: a full 40-hex SHA (what a GPU job records, passed in from outside
    the device copy, which has no .git) shortened to git's 7 characters, like the locally trained
    policies' ``git rev-parse --short``; anything else (short SHA, ``+dirty``, ``?``) unchanged."""
    return commit[:7] if re.fullmatch(r"[0-9a-f]{40}", commit or "") else commit



def _kind(device) -> str:
    return getattr(device, "device_kind", device.platform)


def device_name() -> str:
    """``"<count>x <device kind>"`` of the visible JAX devices, e.g. ``"1x NVIDIA H100 80GB HBM3"``: the
    device a policy was trained on (meta.json)."""
    import jax

    devices = jax.devices()
    return f"{len(devices)}x {_kind(devices[0])}"


def device_string() -> str:
    """``"<device kind> (<host>)"``, e.g. ``"cpu (vm)"``: the device a table or figure was made on."""
    import jax

    return f"{_kind(jax.devices()[0])} ({platform.node() or 'host'})"


def provenance(n_seeds: int | str | dict, n_trials: int | str | None = None, extra: str = "") -> str:
    """One line saying how a figure/table was made: commit, seeds, trials, device, date.

    ``n_seeds``: a count, a text, or ``{mode: seeds}`` (written "3 per mode" when all are equal)."""
    if isinstance(n_seeds, dict):
        counts = set(n_seeds.values())
        n_seeds = (f"{counts.pop()} per mode" if len(counts) == 1
                   else ", ".join(f"{m} {n}" for m, n in n_seeds.items()))
    parts = [f"vs_paper {git_commit()}", f"seeds: {n_seeds}"]
    if n_trials is not None:
        parts.append(f"trials: {n_trials}")
    parts += [f"device: {device_string()}", time.strftime("%Y-%m-%d")]
    if extra:
        parts.append(extra)
    return " | ".join(parts)

