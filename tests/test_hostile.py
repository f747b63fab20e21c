"""The hostile table (`hostile`): every case exits as it must, in one line, without a traceback."""

from __future__ import annotations

import pytest
from hostile import API_CASES, CASES, Scratch, no_traceback

from bimanual.errors import InputError


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_command_line_case(case, tmp_path, cli, request):
    spatial = request.getfixturevalue("spatial_source") if "spatial" in case.id else None
    scratch = Scratch(tmp_path, request.getfixturevalue("trials_source"), spatial)
    work = tmp_path / "work"
    work.mkdir()
    result = cli(*case.build(scratch), cwd=work)
    assert result.returncode == case.status, (result.stdout, result.stderr)
    assert case.message in result.stderr, result.stderr
    assert no_traceback(result.stderr), result.stderr
    assert not (work / "results").exists() and not (tmp_path / "o").exists()
    assert list(tmp_path.glob("**/.*partial*")) == []


@pytest.mark.parametrize("case", API_CASES, ids=[case.id for case in API_CASES])
def test_python_case(case):
    with pytest.raises(InputError, match=None) as raised:
        case.call()
    assert case.message in str(raised.value)
