"""GGA/RMC/VTG pairing in either order, plausibility, UTC order: through the driver's assembler."""

from collections import deque

import pytest

from mavnav.drivers import nmea
from mavnav.drivers.gps_epoch import GGA_WAIT_US, EpochAssembler, GpsStats

GGA = "{t}GGA,{utc},4404.1306,N,12118.8515,W,1,10,0.98,1127.7,M,-19.6,M,,"
RMC_22 = "{t}RMC,{utc},A,4404.1306,N,12118.8515,W,1.94,225.97,130415,,"
RMC_23 = RMC_22 + ",D"
RMC_41 = RMC_23 + ",S"
VTG = "GPVTG,225.97,T,,M,1.94,N,3.59,K,A"


class Feed:
    """Lines into one assembler; returns the fixes each line released."""

    def __init__(self, expect_velocity=True):
        self.stats = GpsStats()
        self.events = deque()
        self.asm = EpochAssembler(self.stats, self.events, latency_us=100_000, expect_velocity=expect_velocity)
        self.t_us = 0

    def __call__(self, body, dt_us=5_000):
        self.t_us += dt_us
        msg = nmea.parse(nmea.sentence(body).decode().strip())
        return self.asm.feed(msg.talker, msg.sentence_type, list(msg.data), self.t_us)


def test_gga_first_waits_for_the_rmc_of_its_epoch_and_keeps_the_gga_stamp():
    feed = Feed()
    assert feed(GGA.format(t="GP", utc="120000.000")) == []          # MediaTek: RMC comes later
    gga_rx = feed.t_us
    feed("GPGSA,A,3,20,16,09,03,07,10,23,19,27,30,,,1.64,0.98,1.31")
    [fix] = feed(RMC_23.format(t="GP", utc="120000.000"))
    assert fix.speed_m_s == pytest.approx(1.0, abs=0.005) and fix.course_deg == 225.97
    assert fix.rx_t_us == gga_rx and fix.t_us == gga_rx - 100_000


def test_rmc_first_gives_the_fix_at_its_gga():
    feed = Feed()
    assert feed(RMC_23.format(t="GN", utc="120000.100")) == []
    [fix] = feed(GGA.format(t="GN", utc="120000.100"))
    assert fix.speed_m_s == pytest.approx(1.0, abs=0.005)


def test_velocity_of_another_epoch_is_never_attached():
    feed = Feed()
    feed(RMC_23.format(t="GP", utc="120000.000"))
    assert feed(GGA.format(t="GP", utc="120001.000")) == []          # new epoch: old RMC forgotten
    [fix] = feed(GGA.format(t="GP", utc="120002.000"))               # next epoch closes it
    assert fix.utc_time == "120001.000" and fix.speed_m_s is None
    assert feed.stats.velocity_missing == 1


@pytest.mark.parametrize("layout", [RMC_22, RMC_23, RMC_41])
def test_rmc_layouts_of_nmea_2_2_to_4_11(layout):
    feed = Feed()
    feed(GGA.format(t="GP", utc="120000.000"))
    [fix] = feed(layout.format(t="GP", utc="120000.000"))
    assert fix.speed_m_s == pytest.approx(1.0, abs=0.005)


@pytest.mark.parametrize("status", ["V,…,D", "A,…,N", "A,…,E", "A,…,D,V"])
def test_rmc_that_says_invalid_gives_no_velocity(status):
    valid, _, rest = status.partition(",…,")
    body = f"GPRMC,120000.000,{valid},4404.1306,N,12118.8515,W,1.94,225.97,130415,,,{rest}"
    feed = Feed()
    feed(GGA.format(t="GP", utc="120000.000"))
    [fix] = feed(body)
    assert fix.speed_m_s is None


@pytest.mark.parametrize("talker", ["GP", "GN", "GL", "GA", "BD", "GB", "GQ"])
def test_every_gnss_talker(talker):
    feed = Feed()
    feed(GGA.format(t=talker, utc="120000.000"))
    assert len(feed(RMC_23.format(t=talker, utc="120000.000"))) == 1


def test_unknown_talker_is_counted_and_dropped():
    feed = Feed(expect_velocity=False)
    assert feed(GGA.format(t="II", utc="120000.000")) == []
    assert feed.stats.implausible == 1


def test_vtg_gives_speed_when_rmc_is_off():
    feed = Feed()
    feed(GGA.format(t="GP", utc="120000.000"))
    [fix] = feed(VTG)
    assert fix.speed_m_s == pytest.approx(1.0, abs=0.005) and fix.course_deg == 225.97


def test_gga_only_stream_stops_waiting_and_a_late_gga_goes_out_on_time():
    feed = Feed()
    assert feed(GGA.format(t="GP", utc="120000.000")) == []
    assert feed.asm.due(feed.t_us + GGA_WAIT_US - 1) == []
    [fix] = feed.asm.due(feed.t_us + GGA_WAIT_US)                  # no RMC came: out without velocity
    assert fix.speed_m_s is None
    feed(GGA.format(t="GP", utc="120001.000"), dt_us=100_000)
    feed.asm.due(feed.t_us + GGA_WAIT_US)
    assert len(feed(GGA.format(t="GP", utc="120002.000"), dt_us=100_000)) == 1   # learnt: no wait now
    feed(RMC_23.format(t="GP", utc="120002.000"))                    # an RMC after its GGA: wait again
    assert feed(GGA.format(t="GP", utc="120003.000")) == []


def test_configured_without_rmc_emits_at_once():
    assert len(Feed(expect_velocity=False)(GGA.format(t="GP", utc="120000.000"))) == 1


def test_second_gga_of_an_epoch_is_a_duplicate():
    feed = Feed(expect_velocity=False)
    feed(GGA.format(t="GP", utc="120000.000"))
    assert feed(GGA.format(t="GN", utc="120000.000")) == []
    assert feed.stats.duplicates == 1 and feed.stats.fixes == 1


def test_utc_going_back_is_dropped_then_a_restarted_receiver_is_followed():
    feed = Feed(expect_velocity=False)
    feed(GGA.format(t="GP", utc="120010.000"))
    assert feed(GGA.format(t="GP", utc="120009.000")) == []
    assert feed.stats.implausible == 1
    fixes = [f for k in range(5) for f in feed(GGA.format(t="GP", utc=f"1000{k:02d}.000"))]
    # the fifth older sentence in a row (BACKWARDS_RESYNC) starts a new session
    assert feed.stats.implausible == 4 and [f.utc_time for f in fixes] == ["100003.000", "100004.000"]
    assert any("UTC went back" in e for e in feed.events)


def test_midnight_is_forward():
    feed = Feed(expect_velocity=False)
    feed(GGA.format(t="GP", utc="235959.900"))
    assert len(feed(GGA.format(t="GP", utc="000000.000"))) == 1 and feed.stats.implausible == 0


BAD_GGA = {
    "latitude over 90": "GPGGA,120000.000,9100.0000,N,12118.8515,W,1,10,0.98,1127.7,M,-19.6,M,,",
    "minutes 60": "GPGGA,120000.000,4460.0000,N,12118.8515,W,1,10,0.98,1127.7,M,-19.6,M,,",
    "longitude over 180": "GPGGA,120000.000,4404.1306,N,18100.0000,W,1,10,0.98,1127.7,M,-19.6,M,,",
    "hemisphere X": "GPGGA,120000.000,4404.1306,X,12118.8515,W,1,10,0.98,1127.7,M,-19.6,M,,",
    "hemisphere N for longitude": "GPGGA,120000.000,4404.1306,N,12118.8515,N,1,10,0.98,1127.7,M,-19.6,M,,",
    "quality 9": "GPGGA,120000.000,4404.1306,N,12118.8515,W,9,10,0.98,1127.7,M,-19.6,M,,",
    "satellites 100": "GPGGA,120000.000,4404.1306,N,12118.8515,W,1,100,0.98,1127.7,M,-19.6,M,,",
    "altitude 10001 m": "GPGGA,120000.000,4404.1306,N,12118.8515,W,1,10,0.98,10001.0,M,-19.6,M,,",
    "altitude -501 m": "GPGGA,120000.000,4404.1306,N,12118.8515,W,1,10,0.98,-501.0,M,-19.6,M,,",
    "altitude in feet": "GPGGA,120000.000,4404.1306,N,12118.8515,W,1,10,0.98,1127.7,F,-19.6,M,,",
    "hour 24": "GPGGA,240000.000,4404.1306,N,12118.8515,W,1,10,0.98,1127.7,M,-19.6,M,,",
    "HDOP 0": "GPGGA,120000.000,4404.1306,N,12118.8515,W,1,10,0.00,1127.7,M,-19.6,M,,",
    "nan altitude": "GPGGA,120000.000,4404.1306,N,12118.8515,W,1,10,0.98,nan,M,-19.6,M,,",
}


@pytest.mark.parametrize("why", sorted(BAD_GGA))
def test_implausible_gga_is_counted_and_dropped(why):
    feed = Feed(expect_velocity=False)
    assert feed(BAD_GGA[why]) == []
    assert feed.stats.implausible == 1 and feed.stats.fixes == 0


@pytest.mark.parametrize("body", [
    "GPRMC,120000.000,A,4404.1306,N,12118.8515,W,-1.0,225.97,130415,,,A",        # negative speed
    "GPRMC,120000.000,A,4404.1306,N,12118.8515,W,1.0,361.00,130415,,,A",         # course past 360
    "GPRMC,120000.000,A,4404.1306,Q,12118.8515,W,1.0,225.97,130415,,,A",         # hemisphere Q
    "GPRMC,120000.000,X,4404.1306,N,12118.8515,W,1.0,225.97,130415,,,A",         # status X
    "GPRMC,120000.000,A,4404.1306,N,12118.8515,W,1.0,225.97,130415,,,Z",         # mode Z
    "GPRMC,120000.000,A,4404.1306,N,12118.8515,W,1.0,225.97,130415",             # 9 fields
])
def test_implausible_rmc_is_counted_and_dropped(body):
    feed = Feed()
    feed(GGA.format(t="GP", utc="120000.000"))
    assert feed(body) == []
    assert feed.stats.implausible == 1


def test_dead_reckoning_and_simulated_quality_are_no_fix():
    for quality in "0678":
        feed = Feed(expect_velocity=False)
        assert feed(GGA.format(t="GP", utc="120000.000").replace(",W,1,", f",W,{quality},")) == []
        assert feed.stats.no_fix == 1 and feed.stats.implausible == 0
