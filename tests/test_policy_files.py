"""The committed policies as a list of files with their sha256 (data/policies/SHA256SUMS): a listed file that
is missing or changed is an error naming it, in the library, the CLI and `make paper`; the export is made from
seed 0 or not at all."""
import re
import subprocess
from pathlib import Path

import pytest

from vs_paper import policies
from vs_paper.policies import PolicyFilesError, check_sums, find_policies, read_sums, write_sums

ROOT = Path(__file__).parents[1]


def _fake_root(tmp_path, seeds=(0, 1)):
    root = tmp_path / "policies"
    for m in ("PLS", "P20"):
        for s in seeds:
            d = root / m / f"seed{s}"
            d.mkdir(parents=True)
            (d / "params.npz").write_bytes(f"{m}{s}".encode())
            (d / "meta.json").write_text("{}")
    return root


def test_sums_list_every_policy_file_and_catch_a_missing_or_changed_one(tmp_path):
    root = _fake_root(tmp_path)
    write_sums(root)
    assert len(read_sums(root)) == 8 and check_sums(root) == 8 and check_sums(root, ["PLS"]) == 4
    assert (root / "SHA256SUMS").read_text().splitlines()[0].endswith("  P20/seed0/meta.json")
    assert set(find_policies(root, ("PLS", "P20"))) == {"PLS", "P20"}
    (root / "PLS" / "seed0" / "params.npz").unlink()
    (root / "P20" / "seed1" / "meta.json").write_text('{"x": 1}')
    with pytest.raises(PolicyFilesError) as e:
        find_policies(root, ("PLS", "P20"))
    msg = str(e.value)
    assert f"{root}/PLS/seed0/params.npz: missing" in msg and f"{root}/P20/seed1/meta.json: sha256 differs" in msg
    assert "python -m vs_paper.policies sums" in msg
    assert check_sums(root, ["HJLS"]) == 0  # another policy's files are not this one's business
    with pytest.raises(PolicyFilesError, match="PLS/seed0/params.npz"):
        find_policies(root, None)
    assert policies.main(["check", str(root)]) == 1
    (root / "SHA256SUMS").write_text("abc  PLS/seed0/params.npz\n")
    with pytest.raises(ValueError, match=r"SHA256SUMS, line 1"):
        check_sums(root)
    (root / "SHA256SUMS").unlink()
    assert check_sums(root) == 0 and policies.main(["check", str(root)]) == 1  # no list: the CLI says so
    assert policies.main(["sums", str(root)]) == 0 and policies.main(["check", str(root)]) == 0


def test_the_committed_list_matches_the_committed_policies():
    """Every committed policy file is listed with its sha256 (a continuation that forgets to rewrite the list
    fails here, not in a user's `make paper`)."""
    root = ROOT / "data" / "policies"
    listed = set(read_sums(root))
    on_disk = {f.relative_to(root).as_posix() for f in root.glob("*/seed*/*") if f.is_file()}
    assert listed == on_disk
    assert check_sums(root) == len(on_disk) >= 21 * 5


def test_make_paper_checks_the_policy_files_before_every_notebook():
    mk = (ROOT / "Makefile").read_text()
    assert re.search(r"^paper: .*check-policies figures/", mk, re.M)
    for target in ("learning_curves.png", "tracking_error.png", "push_boundary_polar.png", "payload_stiffness.png"):
        rule = next(line for line in mk.splitlines() if line.startswith(f"figures/{target}"))
        assert "$(POLICIES)" in rule and rule.endswith("check-policies"), rule
    out = subprocess.run(["make", "-s", "-p", "-n", "-f", "Makefile", "help"], cwd=ROOT, capture_output=True,
                         text=True).stdout
    deps = next(line for line in out.splitlines() if line.startswith("POLICIES := "))
    assert "data/policies/SHA256SUMS" in deps and "data/policies/PLS/seed0/params.npz" in deps


def test_the_export_is_seed_zeros_or_an_error(tmp_path):
    from vs_paper import pipeline

    root = _fake_root(tmp_path, seeds=(1, 2))
    with pytest.raises(PolicyFilesError, match=r"made from its seed 0, which is missing: .*PLS/seed0 \(found: seed1, seed2\)"):
        pipeline.sim2real(root, tmp_path / "fig", tmp_path / "export", ("PLS",), video=False)
    assert not (tmp_path / "export").exists()
