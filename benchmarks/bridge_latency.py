"""Bridge latency: from an IMU sample entering the pipeline to its ODOMETRY bytes leaving the socket.

The bridge runs on the stepped clock (so only the processing is timed), writes to a real UDP
socket on 127.0.0.1 read by a receiver; each timed interval is the ``Bridge.on_imu`` call that
emitted an ODOMETRY (predict, fusions, encoding, ``sendto``), measured with ``perf_counter``.

    python benchmarks/bridge_latency.py [--messages 10000] [--out benchmarks/bridge_latency.md]
"""

from __future__ import annotations

import argparse
import socket
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from report import emit, header  # noqa: E402

from mavnav.bridge.links import UdpLink, parse_url  # noqa: E402
from mavnav.drivers.samples import RangeSample  # noqa: E402
from tests.mavnav.bridge.harness import IMU_PERIOD_US, fix_at, make_bridge, rest_imu  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=10_000)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.setblocking(False)
    link = UdpLink(parse_url(f"udpout:127.0.0.1:{receiver.getsockname()[1]}"))
    clock, _, bridge = make_bridge(Path(tempfile.mkdtemp()), [link])
    latencies, received, k = [], 0, 0
    start = clock.now_us()
    while len(latencies) < args.messages:
        t = start + round(k * IMU_PERIOD_US)
        clock.set_us(t)
        if k % 82 == 0:
            bridge.on_gps(fix_at(t))
            bridge.on_range(RangeSample(t, 0.70, True, 70))
        before = bridge.stats.sent.get("ODOMETRY", 0)
        t0 = time.perf_counter()
        bridge.on_imu(rest_imu(t))
        t1 = time.perf_counter()
        if bridge.stats.sent.get("ODOMETRY", 0) > before:
            latencies.append((t1 - t0) * 1e6)
        if k % 8 == 0:
            bridge.tick()
            while True:
                try:
                    receiver.recv(65536)
                    received += 1
                except BlockingIOError:
                    break
        k += 1
    lat = np.array(latencies)
    p50, p99, worst = np.percentile(lat, 50), np.percentile(lat, 99), lat.max()
    lines = header("Bridge latency: IMU sample in → ODOMETRY bytes out of the UDP socket",
                   f"python benchmarks/bridge_latency.py --messages {args.messages}") + [
        "| messages | p50 µs | p99 µs | max µs | goal p99 |",
        "|---|---|---|---|---|",
        f"| {len(lat)} | {p50:.0f} | {p99:.0f} | {worst:.0f} | ≤ 2000 µs ({'met' if p99 <= 2000 else 'missed'}) |",
        "",
        f"The interval covers the predict, any fusion due at that sample, building and encoding ODOMETRY "
        f"and the `sendto` on 127.0.0.1 ({received} datagrams were read back by the receiver). The max shows the "
        "rare stalls of a shared machine and Python's garbage collector; p99 is the steady state.",
    ]
    link.close()
    receiver.close()
    return emit(lines, args.out)


if __name__ == "__main__":
    sys.exit(main())
