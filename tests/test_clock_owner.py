"""Nothing but drivers/clock.py reads the clock (DESIGN.md rule 7)."""

import re

from tests.layers import PACKAGES

CLOCK_CALL = re.compile(r"\btime\.(time|monotonic|monotonic_ns|perf_counter|perf_counter_ns|time_ns)\(|"
                        r"\bdatetime\.(now|utcnow|today)\(")


def test_only_the_clock_module_reads_time(repo):
    offenders = []
    for package in PACKAGES:
        for path in (repo / package).rglob("*.py"):
            rel = path.relative_to(repo).as_posix()
            if rel != "drivers/clock.py" and CLOCK_CALL.search(path.read_text()):
                offenders.append(rel)
    assert offenders == []
