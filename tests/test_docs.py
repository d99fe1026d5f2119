"""The documentation the code points to is in the repository."""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _tracked():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    files = out.stdout.split() if out.returncode == 0 else []
    if not files:  # not a git checkout: every text file below the repository
        files = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()
                 and ".git" not in p.parts]
    return [ROOT / f for f in files if f.endswith((".py", ".md", ".toml", ".sh", ".txt"))]


def test_every_cited_document_exists():
    """Every ``docs/...md`` a file cites exists, and no file cites a planning note that is
    not part of the repository."""
    cited = set()
    for f in _tracked():
        if not f.exists():
            continue
        text = f.read_text(errors="replace")
        for absent in ("DESIGN" + ".md", "../" + "shared"):
            assert absent not in text, (f, absent)
        cited |= set(re.findall(r"docs/\w[\w./-]*\.md", text))
    assert "docs/model.md" in cited
    for c in cited:
        assert (ROOT / c).exists(), c
