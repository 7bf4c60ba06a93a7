"""A damaged DataFlash log: one warning line with what was skipped, not a line per damaged byte."""

from mavnav.cli import main


def test_damaged_dataflash_import_summarises_the_readers_complaints(shared_data, tmp_path, capfd):
    data = bytearray((shared_data / "ardupilot" / "uob-2023-07-06_10-12-18.bin").read_bytes()[:200_000])
    data[50_000:51_000] = bytes(1000)
    src = tmp_path / "damaged.bin"
    src.write_bytes(data)
    assert main(["import", str(src), "-o", str(tmp_path / "out.tlog")]) == 0
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"warning: {src}: ") and "damaged records skipped" in err[0]
