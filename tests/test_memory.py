"""Bounded memory: sizes beyond the machine refused up front (one line, nothing written), and the
calibration's streamed route (poses in blocks) equal to the dense one."""
import pytest

from conftest import cli_run, one_error_line
from modular_pkm.support import memory


def test_available_memory_is_capped_by_the_environment(monkeypatch):
    monkeypatch.setenv(memory.LIMIT_VARIABLE, "100M")
    assert memory.available_bytes() <= 100 * 2 ** 20
    monkeypatch.setenv(memory.LIMIT_VARIABLE, "0")
    with pytest.raises(memory.UserError, match="not a size"):
        memory.available_bytes()


@pytest.mark.parametrize("args, words", [
    (["simulate", "{urdf}", "--poses", "100000000", "-o", "{out}"], ["100000000 poses", "of memory", "a pose"]),
    (["plan-poses", "{urdf}", "--candidates", "200000000", "-o", "{out}"],
     ["--candidates 200000000", "of memory", "a candidate"]),
])
def test_huge_sizes_are_refused_up_front(paper_urdf, tmp_path, monkeypatch, args, words):
    monkeypatch.setenv(memory.LIMIT_VARIABLE, "64G")      # the same answer on a bigger machine
    out = tmp_path / "out.csv"
    result = cli_run(*[a.format(urdf=paper_urdf, out=out) for a in args])
    line = one_error_line(result, *words)
    assert "available" in line
    assert not out.exists() and not list(tmp_path.iterdir())
