"""The repository's output folders, and rewriting an output only when its content changes.

A table, figure, report or executed notebook whose numbers are unchanged keeps its old file (and so
its old commit and date), so that ``make paper`` on unchanged numbers leaves ``git status`` clean.
:func:`keep_notebook_if_same` does this for an executed notebook (the Makefile calls it as
``python -m vs_paper.report keep-if-same NEW DEST``).
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
POLICY_ROOT = ROOT / "data" / "policies"
FIGURES = ROOT / "figures"
TABLES = FIGURES / "tables"

#: commit hashes and dates/times inside generated text: they change on every run, the numbers need not
_VOLATILE = re.compile(
    r"\b\d{4}-\d{2}-\d{2}(?:[T ]\d{2}:\d{2}(?::\d{2}(?:\.\d+)?)?(?:Z|[+-]\d{2}:?\d{2}| UTC)?)?"
    r"|\b(?:vs_paper|[Cc]ommit) (?:[0-9a-f]{7,40}(?:\+dirty)?|unknown)"
)


def strip_volatile(text: str) -> str:
    """``text`` with commit hashes and timestamps replaced by a placeholder (for "did it change?")."""
    return _VOLATILE.sub("<volatile>", text)


def write_if_changed(path: Path, data: str | bytes, volatile_ok: bool = False) -> bool:
    """Write ``data`` to ``path`` unless the file already holds the same content; returns True if written.

    ``volatile_ok``: also keep the old file when the two differ only in commit hashes / timestamps.
    An unchanged file is touched, so make still sees it as up to date.
    """
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    if path.is_file():
        old = path.read_bytes()
        same = old == raw
        if not same and volatile_ok:
            try:
                same = strip_volatile(old.decode()) == strip_volatile(raw.decode())
            except UnicodeDecodeError:
                same = False
        if same:
            os.utime(path)
            return False
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(raw)
    return True


def relative_to_repo(text: str, root: str | Path = ROOT) -> str:
    """``text`` with the absolute path of the checkout ``root`` written relative to it (``figures/x.png``,
    ``.venv/lib/...``): an executed notebook then shows no machine's folder, and notebooks executed in two
    clones compare equal."""
    root = str(Path(root).resolve())
    return text.replace(root + "/", "").replace(root, ".")


def _notebook_content(text: str) -> str:
    """An executed notebook (its JSON text) reduced to what it computed: no execution metadata, timings or
    stderr."""
    nb = json.loads(text)
    nb.get("metadata", {}).pop("papermill", None)
    for c in nb.get("cells", []):
        c.get("metadata", {}).pop("execution", None)
        c.get("metadata", {}).pop("papermill", None)
        c.pop("execution_count", None)
        c.pop("id", None)  # jupytext and papermill's injected-parameters cell draw random cell ids
        # stderr = progress bars (with rates and times) and library warnings
        c["outputs"] = [{k: v for k, v in o.items() if k != "execution_count"} for o in c.get("outputs", [])
                        if not (o.get("output_type") == "stream" and o.get("name") == "stderr")]
    return strip_volatile(json.dumps(nb, sort_keys=True))


def keep_notebook_if_same(new: str | Path, dest: str | Path, root: str | Path = ROOT) -> bool:
    """Write the executed notebook ``new`` to ``dest``, with paths inside the checkout ``root`` made relative
    (:func:`relative_to_repo`), unless ``dest`` has the same content (see :func:`_notebook_content`);
    returns True if ``dest`` was replaced."""
    new, dest = Path(new), Path(dest)
    text = relative_to_repo(new.read_text(), root)
    if dest.is_file() and _notebook_content(relative_to_repo(dest.read_text(), root)) == _notebook_content(text):
        os.utime(dest)
        return False
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(text)
    return True

