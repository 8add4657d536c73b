"""The user guide builds with Sphinx, warnings as errors, and its example gallery runs (the
extra 'docs'). The docs carry no commit hashes (the project's history is CHANGELOG.md)."""
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC_PACKAGES = ("sphinx", "numpydoc", "myst_parser", "sphinx_gallery")


def test_docs_carry_no_commit_hashes_nor_dated_run_logs():
    bad = []
    for f in sorted((ROOT / "docs").rglob("*.md")):
        for i, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"\b[0-9a-f]{7,40}\b", line) or re.search(r"\b20\d\d-\d\d-\d\d\b|(fast|slow) hour", line):
                bad.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()[:80]}")
    assert not bad, "\n".join(bad)


@pytest.mark.skipif(any(importlib.util.find_spec(m) is None for m in DOC_PACKAGES),
                    reason="the user guide's build needs the extra 'docs' (pip install -e '.[docs]': "
                           "sphinx, numpydoc, myst-parser, sphinx-gallery)")
def test_the_user_guide_builds_with_warnings_as_errors(tmp_path):
    """A copy of docs/ is built (the gallery writes its pages next to the sources), so the
    checkout stays clean; every example script runs."""
    src = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", src, ignore=shutil.ignore_patterns("_build", "auto_examples",
                                                                        "sg_execution_times.rst"))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(src),
                        str(tmp_path / "html")], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, (r.stdout + r.stderr)[-5000:]
    html = tmp_path / "html"
    for page in ("index.html", "getting_started.html", "howto.html", "explanation.html", "reference/api.html",
                 "reference/cli.html", "auto_examples/index.html"):
        assert (html / page).is_file(), page
    api = (html / "reference" / "api.html").read_text(encoding="utf-8")
    assert "find_gait" in api and "slope_deg" in api
    examples = sorted((src / "examples").glob("plot_*.py"))
    images = list((html / "_images").glob("sphx_glr_plot_*.png"))
    assert examples and len(images) >= len(examples)
