import pytest

from mavnav.drivers import nmea


def test_pmtk_sentences_byte_for_byte():
    assert nmea.pmtk_baud(115200) == b"$PMTK251,115200*1F\r\n"
    assert nmea.pmtk_output(False) == b"$PMTK314,0,0,0,1,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0*29\r\n"
    assert nmea.pmtk_output(True) == b"$PMTK314,0,1,0,1,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0*28\r\n"
    assert nmea.pmtk_rate(10) == b"$PMTK220,100*2F\r\n"
    # the thesis's 18-field string would need *35 (SPEC.md §2 erratum)
    assert nmea.checksum("PMTK314,0,0,0,1,0,0,0,0,0,0,0,0,0,0,0,0,0,0") == 0x35
    assert nmea.pmtk_command(nmea.pmtk_rate(5)) == "220"


def test_line_buffer_splits_cleans_and_counts():
    buf = nmea.LineBuffer()
    assert buf.feed(b"\x00\xff$GPGGA,1*00\r\n$GPR") == ["$GPGGA,1*00"]
    assert buf.feed(b"MC,2*00\r\n") == ["$GPRMC,2*00"]
    assert buf.feed(b"garbage without dollar\r\n") == [] and buf.dropped == 1
    assert buf.feed(b"$GP\xfe\xfd*00\r\n") == [] and buf.dropped == 2
    assert buf.feed(b"x" * 500) == [] and buf.dropped == 3
    assert buf.feed(b"\r\n\r\n") == [] and buf.dropped == 3   # blank lines are not errors


def test_parse_requires_a_correct_checksum():
    good = nmea.sentence("GPGGA,123519.000,4807.0380,N,01131.0000,E,1,08,0.9,545.4,M,46.9,M,,").decode().strip()
    assert nmea.parse(good).gps_qual == 1
    with pytest.raises(ValueError):
        nmea.parse(good.split("*")[0])                       # no checksum
    with pytest.raises(ValueError):
        nmea.parse(good[:-2] + "00")                          # wrong checksum
    assert nmea.parse_pmtk("$PMTK001,314,3*36") == ["PMTK001", "314", "3"]
    with pytest.raises(ValueError):
        nmea.parse_pmtk("$PMTK001,314,3*37")
