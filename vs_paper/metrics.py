"""A policy folder's metrics.csv: one row per training iteration, columns sorted by name.

It grows by one row per iteration atomically, as every file of the folder is written (its bytes so far
copied, the row added, then renamed over it), so the rows already written are never re-formatted. A
file that does not parse is a ValueError naming the file and the line.

Layering: above :mod:`vs_paper.checkpoint`, whose atomic :func:`~vs_paper.checkpoint.write_bytes` it uses.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from vs_paper.checkpoint import write_bytes


#: metrics written under another name by earlier code: old column -> today's (the same quantity)
RENAMED_METRICS = {"clipped_reward_frac": "floored_reward_frac"}


def _csv_line(values) -> str:
    buf = io.StringIO()
    csv.writer(buf).writerow(values)  # the csv module's \r\n line ends, as every metrics.csv so far
    return buf.getvalue()


def append_metrics(out: Path, row: dict, first: bool) -> None:
    """Add one iteration's row to ``out/metrics.csv`` (``first``: start the file, with its header), atomically.

    The rows already in the file are copied byte for byte (never parsed and written again); a metric the
    file has that the row lacks is an empty cell. A row with a metric the file has no column for (e.g. a
    resumed run's new arm) rewrites the file once with the columns of both, sorted, each old cell's text
    as it was and the new cells empty. A file that names a metric as :data:`RENAMED_METRICS` did before
    gets the row's value in that column (a resumed run's file keeps its columns)."""
    path = Path(out) / "metrics.csv"
    if first or not path.exists():
        keys = sorted(row)
        write_bytes(path, (_csv_line(keys) + _csv_line([row[k] for k in keys])).encode())
        return
    header, lines = _metrics_lines(path)
    old_names = {new: old for old, new in RENAMED_METRICS.items() if old in header and new not in header}
    row = {old_names.get(k, k): v for k, v in row.items()}
    line = _csv_line([row.get(k, "") for k in header])  # str(float) is its shortest round-trip repr
    if set(row) <= set(header):
        old = path.read_bytes()
        write_bytes(path, old + (b"" if old.endswith(b"\n") else b"\n") + line.encode())
        return
    cols = sorted(set(header) | set(row))
    text = [_csv_line(cols)]
    for cells in lines:
        old_row = dict(zip(header, cells))
        text.append(_csv_line([old_row.get(c, "") for c in cols]))
    text.append(_csv_line([row.get(c, "") for c in cols]))
    write_bytes(path, "".join(text).encode())


def _metrics_lines(path: Path) -> tuple[list[str], list[list[str]]]:
    """``(header, rows as their text cells)`` of a metrics.csv, checked: every row has the header's
    columns, every cell is a number (or empty: a metric the row's iteration did not have) and the
    ``iteration`` column rises. Anything else is a ValueError naming the file and the line."""
    path = Path(path)
    try:
        text = path.read_text()
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not a text file ({e})") from None
    if not text.strip():
        raise ValueError(f"{path}: empty (no header); delete it to start the metrics afresh")
    rows = list(csv.reader(text.splitlines()))
    header = rows[0]
    if "iteration" not in header or len(set(header)) != len(header):
        raise ValueError(f"{path}: line 1 is not a metrics.csv header (it needs an 'iteration' column and "
                         f"distinct names): {','.join(header)[:200]}")
    it_col, last = header.index("iteration"), -math.inf
    for n, cells in enumerate(rows[1:], start=2):
        if len(cells) != len(header):
            raise ValueError(f"{path}: line {n} has {len(cells)} fields, the header {len(header)} (a row cut "
                             "off mid-write?); delete that line and the ones after it")
        for name, c in zip(header, cells):
            try:
                if c != "" or name == "iteration":
                    float(c)
            except ValueError:
                raise ValueError(f"{path}: line {n}, column {name!r}: {c!r} is not a number") from None
        it = float(cells[it_col])
        if it <= last:
            raise ValueError(f"{path}: line {n}: iteration {cells[it_col]} after {last:g}; the iterations must rise")
        last = it
    return header, rows[1:]


def _row(header: list[str], cells: list[str]) -> dict:
    """One row as ``{column: float}`` (an empty cell is NaN), an old column under its new name; a file
    with both (a run resumed across the rename) has each row's value in one of them."""
    row = {k: float(v) if v != "" else math.nan for k, v in zip(header, cells)}
    for old, new in RENAMED_METRICS.items():
        if old in row:
            value = row.pop(old)
            if math.isnan(row.get(new, math.nan)):
                row[new] = value
    return row


def read_metrics(out: Path) -> list[dict]:
    """The rows of ``out/metrics.csv`` as ``{column: float}`` (an empty cell is NaN; old names as
    :data:`RENAMED_METRICS` has them today), checked as :func:`append_metrics` writes it."""
    header, rows = _metrics_lines(Path(out) / "metrics.csv")
    return [_row(header, cells) for cells in rows]


def metrics_until(out: Path, iteration: int) -> list[dict]:
    """Rows of ``out/metrics.csv`` up to ``iteration``. Rows after it (a run cut off between writing
    metrics and its next checkpoint) are dropped from the file, atomically, the others kept byte for byte;
    with none to drop the file is not touched."""
    path = Path(out) / "metrics.csv"
    if not path.exists():
        return []
    header, rows = _metrics_lines(path)
    it_col = header.index("iteration")
    keep = [cells for cells in rows if float(cells[it_col]) <= iteration]
    if len(keep) < len(rows):
        lines = path.read_bytes().splitlines(keepends=True)
        write_bytes(path, b"".join(lines[:1 + len(keep)]))  # the rows rise: the kept ones come first
    return [_row(header, cells) for cells in keep]
