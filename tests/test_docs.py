"""The README's and the documentation's links resolve; the site's pages exist."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)\s]+)\)")


def _local_targets(text: str) -> list[str]:
    return [t.split("#")[0] for t in LINK.findall(text)
            if not re.match(r"[a-z]+:", t) and not t.startswith("#") and t.split("#")[0]]


def test_readme_links_resolve():
    missing = [t for t in _local_targets((REPO / "README.md").read_text(encoding="utf-8"))
               if not (REPO / t).exists()]
    assert not missing, f"README.md links to missing files: {missing}"


def test_every_nav_page_exists_and_staging_copies_linked_files(tmp_path):
    nav = re.findall(r":\s*([\w./-]+\.md)\s*$", (REPO / "mkdocs.yml").read_text(), re.M)
    assert "index.md" in nav
    assert all((REPO / "docs" / p).is_file() for p in nav), nav
    sys.path.insert(0, str(REPO / "docs"))
    try:
        import stage
    finally:
        sys.path.pop(0)
    copied = stage.stage(tmp_path / "site-src")
    for page in (tmp_path / "site-src").rglob("*.md"):
        for target in _local_targets(page.read_text(encoding="utf-8")):
            assert (page.parent / target).exists(), f"{page.name}: {target}"
    assert all(p.is_file() for p in copied)


def test_staging_refuses_a_broken_link(tmp_path, monkeypatch):
    sys.path.insert(0, str(REPO / "docs"))
    try:
        import stage
    finally:
        sys.path.pop(0)
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("see [it](../nowhere/file.png)\n")
    monkeypatch.setattr(stage, "DOCS", docs)
    monkeypatch.setattr(stage, "REPO", tmp_path)
    with pytest.raises(SystemExit, match=r"index.md: links to \.\./nowhere/file.png"):
        stage.stage(tmp_path / "out")
