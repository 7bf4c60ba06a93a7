"""`mavnav replay X -o X` and `mavnav import X -o X` (or -o a link to X) refuse before writing."""

import os

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavnav.cli import main
from mavnav.logs.tlog import TlogWriter


@pytest.fixture
def tlog(tmp_path):
    path = tmp_path / "flight.tlog"
    writer = TlogWriter(path)
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    for k in range(20):
        writer.write(1_700_000_000_000_000 + k * 1000, mav.heartbeat_encode(18, 8, 0, 0, 4).pack(mav))
    writer.close()
    return path


@pytest.mark.parametrize("how", ["same", "hardlink", "symlink", "other spelling"])
def test_output_equal_to_an_input_is_refused_and_the_input_kept(tlog, tmp_path, capsys, how):
    out = {"same": tlog, "other spelling": tmp_path / "." / tlog.name}.get(how, tmp_path / f"{how}.tlog")
    if how == "hardlink":
        os.link(tlog, out)
    elif how == "symlink":
        os.symlink(tlog, out)
    before = tlog.read_bytes()
    for argv in (["replay", str(tlog), "-o", str(out)], ["import", str(tlog), "-o", str(out)]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert err.startswith("error: output ") and "refusing to overwrite it" in err and err.count("\n") == 1
        assert tlog.read_bytes() == before


def test_a_new_output_is_fine(tlog, tmp_path):
    assert main(["replay", str(tlog), "-o", str(tmp_path / "new.tlog")]) == 0
