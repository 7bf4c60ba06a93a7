"""``mavnav import FILE.nmea|.log``: a raw NMEA capture through the GPS driver into GPS_RAW_INT."""

import shutil

import pytest

from mavnav.cli import main
from mavnav.logs.nmea_import import looks_like_nmea
from mavnav.logs.replay import gps_from_message
from mavnav.logs.tlog import read_tlog


def test_mt3339_capture_becomes_gps_raw_int_with_speed(shared_data, tmp_path, capsys):
    out = tmp_path / "gps.tlog"
    assert main(["import", str(shared_data / "nmea" / "mt3339.log"), "-o", str(out)]) == 0
    assert "30 GPS_RAW_INT" in capsys.readouterr().out
    frames = [(t, m) for t, m in read_tlog(out) if m.get_type() == "GPS_RAW_INT"]
    assert len(frames) == 30
    stamps = [t for t, _ in frames]
    assert stamps[0] == 0 and all(b - a == 1_000_000 for a, b in zip(stamps, stamps[1:], strict=False))   # 1 Hz
    first = frames[0][1]
    assert (first.lat, first.lon, first.alt) == (440688433, -1213141917, 1127700)   # 4404.1306 N 12118.8515 W
    assert first.vel == 2 and first.cog == 22597                                   # 0.03 kn, 225.97°
    assert all(m.vel != 65535 for _, m in frames)
    fix = gps_from_message(first, stamps[0])                                       # what replay reads back
    assert fix.speed_m_s == 0.02 and fix.height_m == pytest.approx(1108.1)


def test_nmea_suffix_and_content_are_recognised(shared_data, tmp_path):
    copy = tmp_path / "flight.nmea"
    shutil.copy(shared_data / "nmea" / "mtk-3329.log", copy)
    assert looks_like_nmea(copy) and looks_like_nmea(shared_data / "nmea" / "mtk-3301.log")
    assert not looks_like_nmea(shared_data / "ardupilot" / "uob-2023-07-06_10-12-18.bin")
    assert main(["import", str(copy), "-o", str(tmp_path / "o.tlog")]) == 0


def test_capture_without_a_fix_is_a_clear_error(tmp_path, capsys):
    src = tmp_path / "nofix.nmea"
    src.write_text("$GPGGA,235946.005,8960.000000,N,00000.000000,E,0,0,,137.000,M,13.000,M,,*49\n")
    assert main(["import", str(src), "-o", str(tmp_path / "o.tlog")]) == 1
    assert "no GPS fix in 1 NMEA lines" in capsys.readouterr().err
