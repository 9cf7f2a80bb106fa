"""The stiffness experiment's arms (docs/stiffness_experiment.md; their overrides are data:
:data:`vs_paper.experiments.ARMS`) as config overrides and train flags, for the GPU jobs
(:mod:`vs_paper.jobs`) and the scripts.

Imports nothing heavy: ``python -m vs_paper.arms B --set`` prints an arm's train flags for a shell script.
"""
from __future__ import annotations

import sys
from typing import Any

from vs_paper.experiments import ARMS, FROM_SCRATCH


def overrides(name: str, from_scratch: bool = False) -> dict[str, Any]:
    """The arm's ``{field: value}`` overrides (as :func:`vs_paper.run_config.configs_from` takes them)."""
    if name not in ARMS:
        raise ValueError(f"arm {name!r}: valid arms are {', '.join(ARMS)} (docs/stiffness_experiment.md)")
    return {**ARMS[name], **(FROM_SCRATCH.get(name, {}) if from_scratch else {})}


def _text(v: Any) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


def flags(name: str, style: str = "arm", from_scratch: bool = False) -> list[str]:
    """The arm as train flags: ``style="arm"``: ``["--arm", NAME, "FIELD=VALUE", ...]`` (one program, the
    arm's own folder); ``style="set"``: ``["--set", "FIELD=VALUE", ...]`` (the run's own config)."""
    items = [f"{k}={_text(v)}" for k, v in overrides(name, from_scratch).items()]
    if style == "arm":
        return ["--arm", name, *items]
    if style == "set":
        return [x for kv in items for x in ("--set", kv)]
    raise ValueError(f"style={style!r}: 'arm' or 'set'")


def main(argv=None) -> int:
    """``python -m vs_paper.arms NAME [--set] [--from-scratch]``: print the arm's train flags."""
    argv = list(sys.argv[1:] if argv is None else argv)
    names = [a for a in argv if not a.startswith("--")]
    bad = [a for a in argv if a.startswith("--") and a not in ("--set", "--from-scratch")]
    if len(names) != 1 or bad:
        print(main.__doc__, file=sys.stderr)
        return 2
    try:
        print(" ".join(flags(names[0], "set" if "--set" in argv else "arm", "--from-scratch" in argv)))
    except ValueError as e:
        print(e, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
