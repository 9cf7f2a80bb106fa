"""The trained policies: their names (``<MODE>`` or ``<MODE>_blind``), which exist under a policy root
(``<root>/<name>/seed<N>/``) and how they were trained. The folder's files are :mod:`vs_paper.checkpoint`'s."""
from __future__ import annotations

import json
from pathlib import Path

from vs_paper import paper
from vs_paper.outputs import POLICY_ROOT
from vs_paper.provenance import short_commit

#: the policy root's list of its policy files and their sha256 (``sha256sum -c`` reads it): the policies a
#: full run needs, so that a missing or changed file is an error naming it, never a row silently left out
SUMS = "SHA256SUMS"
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
    first in their order, then the others by name (e.g. a grouping of one's own). Where ``root`` has a
    SHA256SUMS, a file it lists for these policies that is missing or changed raises
    :class:`PolicyFilesError` naming it (:func:`check_sums`)."""
    root = Path(root)
    check_sums(root, modes)  # modes=None: every listed file
    if modes is None:
        names = sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
        modes = [m for m in paper.POLICIES if m in names] + [m for m in names if m not in paper.POLICIES]
    out = {}
    for m in modes:
        dirs = sorted(p for p in (root / m).glob("seed*") if (p / "params.npz").is_file())
        if dirs:
            out[m] = dirs
    return out


class PolicyFilesError(FileNotFoundError):
    """A policy file that ``<root>/SHA256SUMS`` lists is missing, unreadable or changed."""


def read_sums(root: str | Path) -> dict[str, str]:
    """``{path relative to root: sha256}`` of ``root/SHA256SUMS``; ``{}`` where the root has none."""
    path = Path(root) / SUMS
    if not path.is_file():
        return {}
    out = {}
    for i, line in enumerate(path.read_text().splitlines(), 1):
        digest, sep, name = line.partition("  ")
        if not sep or len(digest) != 64 or not name or name.startswith("/") or ".." in Path(name).parts:
            raise ValueError(f"{path}, line {i}: expected '<sha256>  <policy>/seed<N>/<file>', got {line!r}")
        out[name] = digest
    return out


def check_sums(root: str | Path = POLICY_ROOT, names=None) -> int:
    """Check the files ``root/SHA256SUMS`` lists (of the policies ``names`` only, e.g. ``("PLS",)``; None:
    all): each must exist and have its recorded sha256. Raises :class:`PolicyFilesError` naming every file
    that does not; returns how many were checked (0 without a SHA256SUMS)."""
    from vs_paper.checkpoint import file_sha256

    root = Path(root)
    sums = read_sums(root)
    wanted = None if names is None else set(names)
    bad = []
    n = 0
    for name, digest in sums.items():
        if wanted is not None and name.split("/", 1)[0] not in wanted:
            continue
        n += 1
        f = root / name
        try:
            got = file_sha256(f)
        except OSError as e:
            bad.append(f"{f}: {'missing' if not f.exists() else e.strerror or e}")
            continue
        if got != digest:
            bad.append(f"{f}: sha256 differs from {root / SUMS} (changed since it was written)")
    if bad:
        raise PolicyFilesError(
            f"{len(bad)} policy file(s) listed in {root / SUMS} cannot be used:\n  " + "\n  ".join(bad)
            + f"\nRestore them (git checkout -- {root}), or, if the change is meant (new policies), rewrite the "
              f"list: python -m vs_paper.policies sums {root}")
    return n


def write_sums(root: str | Path = POLICY_ROOT) -> Path:
    """Write ``root/SHA256SUMS`` for every file of every ``<policy>/seed<N>/`` folder under ``root``
    (optimizer checkpoints left out: they are not committed), atomically."""
    from vs_paper.checkpoint import file_sha256

    root = Path(root)
    files = sorted(f for f in root.glob("*/seed*/*") if f.is_file() and not f.name.endswith(".tmp"))
    if not files:
        raise FileNotFoundError(f"{root}: no <policy>/seed<N>/ files to list")
    text = "".join(f"{file_sha256(f)}  {f.relative_to(root).as_posix()}\n" for f in files)
    tmp = root / (SUMS + ".tmp")
    tmp.write_text(text)
    tmp.replace(root / SUMS)
    return root / SUMS


def main(argv=None) -> int:
    """``python -m vs_paper.policies check|sums [ROOT]``: check the policy files against ROOT/SHA256SUMS
    (default data/policies), or rewrite it from the files there."""
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ("check", "sums") or len(argv) > 2:
        print(main.__doc__, file=sys.stderr)
        return 2
    root = Path(argv[1]) if len(argv) > 1 else POLICY_ROOT
    try:
        if argv[0] == "sums":
            path = write_sums(root)
            print(f"{path}: {len(read_sums(root))} files")
            return 0
        if not (root / SUMS).is_file():
            print(f"{root / SUMS} not found: write it with python -m vs_paper.policies sums {root}", file=sys.stderr)
            return 1
        n = check_sums(root)
    except (OSError, ValueError) as e:
        print(e, file=sys.stderr)
        return 1
    print(f"{root}: {n} policy files as listed in {SUMS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


def missing_policies_message(found: dict, modes=paper.MODES, root=POLICY_ROOT) -> str:
    missing = [m for m in modes if m not in found]
    if not missing:
        return ""
    return (f"No trained policy for {missing} under {root}. Train them with notebooks/01_train.py "
            "(TRAIN=1 make paper, on a GPU) or python -m vs_paper.training; these rows are left out.")


def policy_status(policy_dir: Path) -> dict:
    """Training facts of one policy dir (meta.json, walking_check.json) and whether it is under-trained."""
    d = Path(policy_dir)
    meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
    wc = json.loads((d / "walking_check.json").read_text()) if (d / "walking_check.json").is_file() else None
    stale = ""
    if wc is not None:  # a check records the sha256 of the files it checked (older checks do not): of these?
        from vs_paper.checkpoint import FINGERPRINT_FILES, file_sha256

        if any(k in wc and (not (d / f).is_file() or wc[k] != file_sha256(d / f)) for k, f in FINGERPRINT_FILES.items()):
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
