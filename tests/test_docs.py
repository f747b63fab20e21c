"""The documentation site builds without a warning, executing every tutorial."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.docs
def test_site_builds_strictly(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "MPLBACKEND": "Agg"}
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    tutorial = (tmp_path / "site" / "tutorials" / "paper-prediction" / "index.html").read_text()
    assert "data:image/png;base64" in tutorial and "Traceback" not in tutorial
    for page in (
        "reference/api",
        "reference/cli",
        "concepts/model",
        "tutorials/analyse-experiment",
    ):
        assert (tmp_path / "site" / page / "index.html").is_file()
