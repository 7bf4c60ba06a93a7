"""The real GPS driver on real receivers' output: every shared capture against gpsd's decoding.

gpsd's ``.chk`` interleaves each sentence with the reports it produced; a TPV belongs to the epoch
of the last timed sentence before it, and the last TPV of an epoch is gpsd's complete answer for
it (its earlier TPVs can carry a speed gpsd computed from position differences, which the RMC of
the epoch then replaces).
"""

import json

import pytest

from mavnav.logs.nmea_import import decode_capture

CAPTURES = {"mt3339.log": 30, "mtk-3329.log": 4, "mtk-3301.log": 4}
UTC_FIELD = {"GGA": 1, "RMC": 1, "ZDA": 1, "GNS": 1, "GLL": 5}


def gpsd_epochs(chk_text: str) -> dict[str, dict]:
    """UTC (as the sentence writes it) → gpsd's last TPV for that epoch."""
    epochs, utc = {}, None
    for line in chk_text.splitlines():
        if line.startswith("$"):
            fields = line.split("*")[0].split(",")
            index = UTC_FIELD.get(fields[0][3:6])
            if index is not None and len(fields) > index and fields[index]:
                utc = fields[index]
        elif line.startswith("{") and utc is not None:
            report = json.loads(line)
            if report.get("class") == "TPV" and "lat" in report:
                epochs[utc] = report
    return epochs


def gga_fix_times(log_text: str) -> list[str]:
    """The UTC of every GGA with fix quality 1–5, read straight from the capture's text."""
    out = []
    for line in log_text.splitlines():
        fields = line.split("*")[0].split(",")
        if fields[0].endswith("GGA") and len(fields) > 6 and fields[6] in "12345" and fields[6]:
            out.append(fields[1])
    return out


@pytest.mark.parametrize("name", sorted(CAPTURES))
def test_each_fix_matches_gpsd_and_has_speed_where_gpsd_has_it(shared_data, name):
    log = shared_data / "nmea" / name
    gpsd = gpsd_epochs((shared_data / "nmea" / f"{name}.chk").read_text())
    result = decode_capture(log)
    fixes = result.fixes
    assert len(fixes) == CAPTURES[name]
    assert [f.utc_time for f in fixes] == gga_fix_times(log.read_text())
    with_speed = 0
    for fix in fixes:
        tpv = gpsd[fix.utc_time]
        assert fix.lat_deg == pytest.approx(tpv["lat"], abs=1e-7), fix.utc_time
        assert fix.lon_deg == pytest.approx(tpv["lon"], abs=1e-7), fix.utc_time
        assert fix.alt_msl_m == pytest.approx(tpv["altMSL"], abs=0.1), fix.utc_time
        if "speed" in tpv:
            assert fix.speed_m_s is not None, f"{name} {fix.utc_time}: gpsd has a speed, the driver none"
            assert fix.speed_m_s == pytest.approx(tpv["speed"], abs=0.01), fix.utc_time
            with_speed += 1
        if "track" in tpv:
            assert fix.course_deg == pytest.approx(tpv["track"], abs=0.01), fix.utc_time
    assert with_speed >= len(fixes) - 1            # mtk-3301's first fix: gpsd has no speed yet
    assert result.stats.implausible == 0 and result.stats.velocity_missing == 0
