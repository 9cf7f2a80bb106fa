"""The trained policies: their names (``<MODE>`` or ``<MODE>_blind``), which exist under a policy root
(``<root>/<name>/seed<N>/``) and how they were trained. The folder's files are :mod:`vs_paper.checkpoint`'s."""
from __future__ import annotations

import json
from pathlib import Path

from vs_paper import paper
from vs_paper.outputs import POLICY_ROOT
from vs_paper.provenance import short_commit

MIN_ENV_STEPS = 200_000_000  # below this a policy is flagged under-trained (the paper: ~393 M per policy)
BLIND_SUFFIX = "_blind"  # a blind policy's name: its mode and this (its blindness itself is in env_config.json)


# ---- names ---------------------------------------------------------------------------------------------
def policy_name(mode: str, blind: bool) -> str:
    """The policy's (folder) name: ``("PLS", True)`` -> ``"PLS_blind"``, ``("HJLS", False)`` -> ``"HJLS"``."""
    return mode + (BLIND_SUFFIX if blind else "")


def split_policy_name(name: str) -> tuple[str, bool]:
    """``"PLS_blind"`` -> ``("PLS", True)``; ``"HJLS"`` -> ``("HJLS", False)``; the mode is not checked."""
    return (name.removesuffix(BLIND_SUFFIX), True) if name.endswith(BLIND_SUFFIX) else (name, False)


def policy_spec(name: str) -> tuple[str, bool]:
    """:func:`split_policy_name`, raising ValueError (with the valid modes) unless the mode is registered."""
    from vs_paper.stiffness import get_mode

    mode, blind = split_policy_name(name)
    get_mode(mode)
    return mode, blind


# ---- which policies exist ------------------------------------------------------------------------------
def find_policies(root: str | Path = POLICY_ROOT, modes=paper.MODES) -> dict[str, list[Path]]:
    """``{mode: [policy dirs, by seed]}`` for policies under ``root/<MODE>/seed<N>/`` (modes without one omitted).

    ``modes=None``: every policy folder under ``root``, the paper's (:data:`vs_paper.paper.POLICIES`)
    first in their order, then the others by name (e.g. a grouping of one's own)."""
    root = Path(root)
    if modes is None:
        names = sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
        modes = [m for m in paper.POLICIES if m in names] + [m for m in names if m not in paper.POLICIES]
    out = {}
    for m in modes:
        dirs = sorted(p for p in (root / m).glob("seed*") if (p / "params.npz").is_file())
        if dirs:
            out[m] = dirs
    return out


def missing_policies_message(found: dict, modes=paper.MODES, root=POLICY_ROOT) -> str:
    missing = [m for m in modes if m not in found]
    if not missing:
        return ""
    return (f"No trained policy for {missing} under {root}. Train them with notebooks/01_train.py "
            "(TRAIN=1 make paper, on a GPU) or python -m vs_paper.train; these rows are left out.")


def policy_status(policy_dir: Path) -> dict:
    """Training facts of one policy dir (meta.json, walking_check.json) and whether it is under-trained."""
    d = Path(policy_dir)
    meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
    wc = json.loads((d / "walking_check.json").read_text()) if (d / "walking_check.json").is_file() else None
    stale = ""
    if wc is not None:  # a check records the sha256 of the files it checked (older checks do not): of these?
        from vs_paper.checkpoint import file_sha256

        files = {"params_sha256": "params.npz", "env_config_sha256": "env_config.json"}
        if any(k in wc and (not (d / f).is_file() or wc[k] != file_sha256(d / f)) for k, f in files.items()):
            stale = "walking check of other params (rerun scripts/walking_check.py)"
    steps = meta.get("env_steps")
    reasons = []
    if wc is None:
        reasons.append("no walking check")
    elif stale:
        reasons.append(stale)
    elif not wc.get("passes", False):
        reasons.append("walking check failed")
    if steps is None or steps < MIN_ENV_STEPS:
        reasons.append(f"{(steps or 0) / 1e6:.1f} M < {MIN_ENV_STEPS / 1e6:.0f} M env steps")
    return {"policy": f"{d.parent.name}/{d.name}", "env_steps": steps, "device": meta.get("device", "?"),
            "commit": short_commit(meta.get("commit", "?")), "walking_check": wc, "under_trained": bool(reasons),
            "reasons": reasons}


def training_note(found: dict[str, list[Path]]) -> str:
    """How the policies in ``found`` (:func:`find_policies`) were trained, one clause per set of equal
    facts (env steps, device, commit of meta.json), e.g. ``seed0 of all 7 policies: 202.5 M env steps on
    1x H100 at ced7495; seed1, seed2 of all 7 policies: ...`` — 21 policies in two clauses, not 21.
    A policy folder without meta.json counts as ``? env steps on ? at ?``."""
    names = list(found)
    groups: dict[tuple, dict[str, list[str]]] = {}  # facts -> seed -> policies
    for m, dirs in found.items():
        for d in dirs:
            meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
            steps = meta.get("env_steps")
            facts = (f"{steps / 1e6:.1f} M" if steps is not None else "?", meta.get("device", "?"),
                     short_commit(meta.get("commit", "?")))
            groups.setdefault(facts, {}).setdefault(d.name, []).append(m)
    clauses = []
    for (steps, device, commit), by_seed in groups.items():
        by_set: dict[tuple, list[str]] = {}  # seeds sharing the same policies are said once
        for seed, ms in by_seed.items():
            by_set.setdefault(tuple(ms), []).append(seed)
        for ms, seeds in by_set.items():
            who = f"all {len(names)} policies" if len(names) > 1 and list(ms) == names else " ".join(ms)
            clauses.append(f"{', '.join(seeds)} of {who}: {steps} env steps on {device} at {commit}")
    return "; ".join(clauses)
