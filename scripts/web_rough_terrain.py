"""vs_paper.sim2sim's "rough" terrain for the page: the step geoms that ``sim2sim.rough_terrain_xml(seed)``
puts into assets/go2.xml, as the MJCF lines themselves, written to web/rough_terrain.json. The page inserts
them before the floor geom exactly as sim2sim does, so its rough scenario is sim2sim's model (the boxes come
from numpy's generator, which the page does not reimplement). tests/test_web.py checks the file is current.

    .venv/bin/python scripts/web_rough_terrain.py [--seed 0] [--out web/rough_terrain.json] [--check]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vs_paper import sim2sim

ROOT = Path(__file__).resolve().parent.parent
ANCHOR = '<geom name="floor"'
# [m] the box centres' ranges in sim2sim.rough_terrain_xml (x in [-1, extent), y in [-extent/2, extent/2) with
# its extent 6): the page repeats the patch with these periods around the walking robot, so the rough floor
# never ends (web/src/sim.js Sim.follow)
TILE = {"x": [-1.0, 6.0], "y": [-3.0, 3.0]}


def terrain(seed: int = 0) -> dict:
    """{seed, anchor, tile, lines}: the step geoms' MJCF lines, in sim2sim's order, where they go, and the
    patch they fill (TILE)."""
    xml = sim2sim.rough_terrain_xml(seed)
    lines = [line.strip() for line in xml.splitlines() if line.strip().startswith('<geom name="step')]
    return {"about": "vs_paper.sim2sim.rough_terrain_xml(seed) step geoms; made by scripts/web_rough_terrain.py",
            "seed": seed, "anchor": ANCHOR, "tile": TILE, "lines": lines}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0, help="sim2sim's terrain seed (its rough scenario uses 0)")
    ap.add_argument("--out", type=Path, default=ROOT / "web" / "rough_terrain.json")
    ap.add_argument("--check", action="store_true", help="exit 1 if --out differs from what would be written")
    a = ap.parse_args(argv)
    text = json.dumps(terrain(a.seed), indent=0) + "\n"
    if a.check:
        same = a.out.is_file() and a.out.read_text() == text
        print(f"{a.out}: {'current' if same else 'stale: rerun scripts/web_rough_terrain.py'}")
        return 0 if same else 1
    a.out.write_text(text)
    print(f"wrote {a.out} ({len(terrain(a.seed)['lines'])} steps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
