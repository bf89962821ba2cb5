"""Stage the documentation for MkDocs: ``docs/`` plus every repository file its pages link to.

The pages in ``docs/`` link to repository files the way a reader of the repository sees them
(``../examples/results/citation.png``, ``../bench/results/paper.md``). MkDocs only serves files
under its ``docs_dir``, so ``make docs`` copies the pages into ``out/docs-src/``, copies each
linked repository file next to them under its repository path, and drops the leading ``../``
of those links. A link to a file that does not exist is an error (the build is strict).

Usage: ``python docs/stage.py OUT_DIR``
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
#: Markdown links and images whose target is a relative path out of docs/ (``](../x)``).
LINK = re.compile(r"\]\(\.\./([^)#\s]+)(#[^)\s]*)?\)")


def stage(out: Path) -> list[Path]:
    """Copy the pages and their repository targets into ``out``; return the copied targets."""
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    copied: list[Path] = []
    for page in sorted(DOCS.rglob("*.md")):
        rel = page.relative_to(DOCS)
        text = page.read_text(encoding="utf-8")
        for target, _ in LINK.findall(text):
            src = (page.parent / ".." / target).resolve()
            if not src.is_file():
                raise SystemExit(f"{page.relative_to(REPO)}: links to ../{target}, no such file")
            dst = out / src.relative_to(REPO)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
            copied.append(dst)
        dst = out / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_text(LINK.sub(lambda m: f"]({m.group(1)}{m.group(2) or ''})", text),
                       encoding="utf-8")
    return copied


if __name__ == "__main__":
    stage(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "out" / "docs-src")
