"""The package's layers hold: import-linter's contracts of pyproject.toml (no import cycle, no
planar module importing the 3-D package, no result importing a figure, the top-level modules
in layers), and no module of the package over 400 lines."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import bimanual

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 400


def test_import_contracts_are_kept():
    command = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    result = subprocess.run(
        [command, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
    assert "0 broken" in result.stdout and "BROKEN" not in result.stdout


def test_no_module_is_over_400_lines():
    package = Path(bimanual.__file__).parent
    long = {
        str(path.relative_to(package)): n
        for path in package.rglob("*.py")
        if (n := len(path.read_text().splitlines())) > MAX_LINES
    }
    assert long == {}, f"modules over {MAX_LINES} lines: {long}"
