from pathlib import Path

from sumo_scenarios.provenance import PACKAGES, code_sha256, project_versions


def _tree(root: Path, source: str, notes: str) -> Path:
    for package in PACKAGES:
        (root / package / "sub").mkdir(parents=True)
        (root / package / "sub" / "mod.py").write_text(source)
        (root / package / "README.md").write_text(notes)
    return root


def test_code_hash_follows_the_python_sources_only(tmp_path):
    base = code_sha256(_tree(tmp_path / "a", "x = 1\n", "notes"))
    assert code_sha256(_tree(tmp_path / "b", "x = 1\n", "other notes")) == base
    assert code_sha256(_tree(tmp_path / "c", "x = 2\n", "notes")) != base


def test_project_versions_hash_this_checkout():
    versions = project_versions()
    assert len(versions["code_sha256"]) == 64
    assert versions["code_sha256"] == code_sha256()
