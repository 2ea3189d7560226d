from __future__ import annotations

import json
import shutil

import pytest

from magguide.export.cbuild import CController, compile_c


@pytest.mark.parametrize("extra", [[], ["--sensing", "realistic", "--float32"]])
def test_export_c_writes_a_controller_that_compiles(cli, tmp_path, extra):
    out = tmp_path / "bench"
    code, stdout, _ = cli("export", "c", "--out", str(out), "--json", *extra)
    assert code == 0
    data = json.loads(stdout)
    assert sorted(p.rsplit("/", 1)[-1] for p in data["files"]) == [
        "magguide_ctrl.c",
        "magguide_ctrl.h",
    ]
    assert data["nu"] == 12 and data["ny"] == (24 if extra else 36)
    assert data["inputs"][:2] == ["gap P1+x", "gap P1-x"]
    header = (out / "magguide_ctrl.h").read_text()
    assert ("float (--float32)" in header) == bool(extra)
    if shutil.which("cc"):
        lib = CController(compile_c(out))
        assert lib.ny == data["ny"]


def test_export_c_keeps_other_files_and_takes_config_and_method(cli, tmp_path):
    (tmp_path / "main.c").write_text("/* the bench's own harness */\n")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[controller]\nsample_rate = 5000.0\n")
    code, stdout, _ = cli(
        "export", "c", "--config", str(cfg), "--method", "lqr", "--out", str(tmp_path)
    )
    assert code == 0 and (tmp_path / "main.c").exists()
    header = (tmp_path / "magguide_ctrl.h").read_text()
    assert "method lqr, 5000 Hz" in header and "#define MAGGUIDE_SAMPLE_TIME 0.0002" in header


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controller", "continuous"], "only a digital controller can be exported"),
        (["--sensing", "telepathic"], "sensing = 'telepathic'"),
        (["--method", "magic"], "method = 'magic'"),
        (["--method", "comfort"], "method 'comfort': the export covers"),  # was a traceback
    ],
)
def test_export_c_bad_input_one_line_exit_2(cli, tmp_path, args, message):
    out = tmp_path / "ctrl"
    code, _, err = cli("export", "c", "--out", str(out), *args)
    assert code == 2 and message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()  # nothing left that looks like an export


def test_export_c_needs_out(cli):
    code, _, err = cli("export", "c")
    assert code == 2 and "--out" in err
