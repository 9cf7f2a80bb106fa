"""The README's numbers are the committed files' and the report's; make help lists the targets."""
import json
import re
import subprocess
from pathlib import Path



ROOT = Path(__file__).resolve().parent.parent
POLICIES = ROOT / "data" / "policies"


def test_readme_numbers_are_the_committed_files():
    """The README's and docs/library.md's numbers are those of the committed files, and the README's cell
    count is the report's (figures/vs_paper.md counts them: vs_paper.tolerances)."""
    text = " ".join((ROOT / "README.md").read_text().split() + (ROOT / "docs" / "library.md").read_text().split())
    report = (ROOT / "figures" / "vs_paper.md").read_text()
    n_in, n_all = re.search(r"\*\*(\d+) of (\d+) compared cells are within", report).groups()
    assert f"**{n_in} of the {n_all} compared cells are within the paper's tolerances**" in text
    blind = json.loads((POLICIES / "PLS_blind" / "seed0" / "walking_check.json").read_text())
    assert f"mean {blind['vx_mean']:.3f} m/s for a 0.5 m/s command, no fall" in text and not blind["fell"]
    checks = {d: json.loads((d / "walking_check.json").read_text()) for d in sorted(POLICIES.glob("*/seed*"))}
    assert f"**All {len(checks)} pass the walking check**" in text and all(c["passes"] for c in checks.values())
    from vs_paper.evaluate import WALK_TOLERANCE

    margin = WALK_TOLERANCE - checks[POLICIES / "P20" / "seed0"]["vel_error"]
    assert f"P20 seed 0 by {margin * 1000:.0f} mm/s" in text
    assert f"with the {len(checks)} committed policies" in text
    slow = {d: json.loads((d / "slow_check.json").read_text()) for d in checks}
    assert f"**{sum(not c['passes'] for c in slow.values())} of {len(slow)} fall under slow commands**" in text
    assert all(slow[d]["passes"] for d in slow if d.parent.name == "PLS_blind")  # "PLS_blind on none of its seeds"


def test_make_help_lists_the_targets():
    r = subprocess.run(["make", "-s", "help"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    for target in ("make paper", "make test", "make lab", "make notebook-help"):
        assert target in r.stdout
