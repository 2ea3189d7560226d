"""The helpers the simulation commands share: the progress bar around a run, the
``--out`` writer and the warning line."""

from __future__ import annotations

import pytest

from magguide.cli import output
from magguide.errors import ConfigError


def test_write_outputs_to_none_writes_nothing():
    def write(folder):
        raise AssertionError("called")

    assert output.write_outputs_to(None, write) == []


def test_write_outputs_to_returns_the_files_and_names_out_on_an_io_error(tmp_path):
    assert output.write_outputs_to(tmp_path, lambda folder: [folder / "a"]) == [tmp_path / "a"]

    def fail(folder):
        raise PermissionError(13, "Permission denied")

    with pytest.raises(ConfigError) as info:
        output.write_outputs_to(tmp_path, fail)
    assert str(info.value) == f"--out {tmp_path}: cannot write: Permission denied"


def test_progress_bar_is_closed_also_on_an_error(monkeypatch):
    closed = []
    monkeypatch.setattr(output.RunProgress, "close", lambda self: closed.append(self.label))
    with pytest.raises(RuntimeError), output.progress_bar("simulating") as bar:
        assert isinstance(bar, output.RunProgress)
        raise RuntimeError("boom")
    assert closed == ["simulating"]


def test_print_warning_is_one_plain_line(capsys):
    output.print_warning("the run stopped early: [bold]touchdown[/bold]")
    assert capsys.readouterr().err == "warning: the run stopped early: [bold]touchdown[/bold]\n"
