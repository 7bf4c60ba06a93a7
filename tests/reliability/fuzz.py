"""Fuzz drivers and links with mutated and random input; shared by the tests and the report."""

from __future__ import annotations

import random

from mavnav.drivers import nmea
from mavnav.drivers.clock import SteppedClock
from mavnav.drivers.ls20031 import Ls20031
from mavnav.sitl.devices.ls20031 import FakeLs20031, FakeSerialLink, TrueFix, format_epoch

MUTATIONS = ("flip", "truncate", "insert", "delete", "swap_fields", "random", "garbage_prefix", "drop_star")


def valid_checksum(line: bytes) -> bool:
    """Whether the sentence in ``line`` (from its last ``$``, as NMEA framing goes) checks out."""
    text = line.strip()
    text = text[text.rfind(b"$"):] if b"$" in text else b""
    if not text.startswith(b"$") or b"*" not in text:
        return False
    body, _, given = text[1:].partition(b"*")
    try:
        return int(given[:2], 16) == nmea.checksum(body.decode("ascii")) and len(given.strip()) == 2
    except (ValueError, UnicodeDecodeError):
        return False


def mutate(rng: random.Random, line: bytes) -> bytes:
    kind = rng.choice(MUTATIONS)
    b = bytearray(line.rstrip(b"\r\n"))
    if kind == "flip" and b:
        i = rng.randrange(len(b))
        b[i] ^= 1 << rng.randrange(8)
    elif kind == "truncate":
        b = b[:rng.randrange(len(b) + 1)]
    elif kind == "insert":
        i = rng.randrange(len(b) + 1)
        b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 5)))
    elif kind == "delete" and b:
        i = rng.randrange(len(b))
        del b[i:i + rng.randint(1, 5)]
    elif kind == "swap_fields":
        parts = bytes(b).split(b",")
        if len(parts) > 3:
            i, j = rng.sample(range(1, len(parts) - 1), 2)
            parts[i], parts[j] = parts[j], parts[i]
        b = bytearray(b",".join(parts))
    elif kind == "random":
        b = bytearray(rng.randrange(256) for _ in range(rng.randint(0, 100)))
    elif kind == "garbage_prefix":
        b = bytearray(bytes(rng.randrange(256) for _ in range(rng.randint(1, 10)))) + b
    elif kind == "drop_star":
        b = b.replace(b"*", b"")
    return bytes(b) + b"\r\n"


def fuzz_gps(lines: int, seed: int = 1) -> dict:
    """Feed ``lines`` mutated/random NMEA lines, one per poll; count escapes and bad fixes."""
    rng = random.Random(seed)
    clock = SteppedClock(0)
    device = FakeLs20031(clock)
    gps = Ls20031(FakeSerialLink(device), clock)
    for _ in range(300):                      # configure, then silence the fake
        clock.advance_us(10_000)
        gps.poll()
    device.silent = True
    gps._port.read(1 << 20)
    seeds = [s + b"\n" for s in format_epoch(1_000_000, TrueFix(), True, True).split(b"\n") if s]
    result = {"lines": 0, "escaped": 0, "fixes_from_bad_lines": 0, "fixes": 0, "valid_after_mutation": 0}
    for _ in range(lines):
        line = mutate(rng, rng.choice(seeds))
        good = valid_checksum(line)
        result["valid_after_mutation"] += good
        gps._port._rx += line
        try:
            fixes = gps.poll()
        except Exception:   # noqa: BLE001 - counting what escapes is the point
            result["escaped"] += 1
            continue
        result["fixes"] += len(fixes)
        if fixes and not good:
            result["fixes_from_bad_lines"] += len(fixes)
        result["lines"] += 1
    result["bad_lines_counted"] = gps.bad_lines
    return result


def mavlink_junk(rng: random.Random, size: int, good_frames: list[bytes]) -> bytes:
    """Random bytes with mutated real frames mixed in (bit flips, cuts, bad CRCs)."""
    out = bytearray()
    while len(out) < size:
        r = rng.random()
        if r < 0.5:
            out += bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
        else:
            f = bytearray(rng.choice(good_frames))
            if r < 0.7:
                f[rng.randrange(len(f))] ^= 1 << rng.randrange(8)
            elif r < 0.85:
                f = f[:rng.randrange(1, len(f))]
            out += f
    return bytes(out[:size])


def storm_param_set(rng: random.Random, specs, k: int):
    """One PARAM_SET of a storm: ``(category, (target_system, target_component), name, value)``;
    40 % valid, 40 % invalid values, 10 % for another system or component, 10 % unknown names."""
    import math

    spec, kind = rng.choice(specs), rng.random()
    if kind < 0.4:
        return "valid", (1, 191), spec.name.encode(), rng.uniform(spec.min, spec.max)
    if kind < 0.8:
        value = rng.choice([math.nan, math.inf, -math.inf, spec.min - 1 - abs(spec.min), spec.max * 10 + 1])
        return "invalid", (1, 191), spec.name.encode(), value
    if kind < 0.9:
        return "wrong target", rng.choice([(1, 1), (2, 191), (1, 197)]), spec.name.encode(), \
            rng.uniform(spec.min, spec.max)
    return "invalid", (1, 191), b"EKF_NOPE_%d" % k, 1.0


def junk_into_pty(sim, total_bytes: int, seconds: float, seed: int = 5) -> None:
    """Schedule ``total_bytes`` of MAVLink junk from the fake autopilot's side of the pty."""
    import os

    rng = random.Random(seed)
    ap = sim.autopilot
    good = [ap.mav.heartbeat_encode(2, 3, 0, 0, 4).pack(ap.mav),
            ap.mav.param_set_encode(1, 191, b"EKF_SONAR_SIG", 0.02, 9).pack(ap.mav)]
    chunk = max(1, int(total_bytes / (seconds * 100)))
    sim.junk_sent = 0

    def write():
        if sim.junk_sent < total_bytes:
            data = mavlink_junk(rng, chunk, good)
            try:
                sim.junk_sent += os.write(ap._master, data)
            except BlockingIOError:
                pass
    sim.loop.every(10_000, write, sim.clock.now_us() + 1_500_000, priority=4)


def junk_over_tcp(total_bytes: int, seconds: float = 4.0, seed: int = 6) -> dict:
    """A TCP 'autopilot' that sends junk to the bridge's TCP client link; the bridge keeps its rate."""
    import socket
    import tempfile
    from pathlib import Path

    from mavnav.bridge.links import TcpLink, parse_url
    from tests.mavnav.bridge.harness import drive, make_bridge

    rng = random.Random(seed)
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    link = TcpLink(parse_url(f"tcp:127.0.0.1:{server.getsockname()[1]}"))
    clock, _, bridge = make_bridge(Path(tempfile.mkdtemp()), [link])
    drive(bridge, clock, 0.05)
    conn, _ = server.accept()
    conn.setblocking(False)
    drive(bridge, clock, 1.2)
    from pymavlink.dialects.v20 import common as mavlink2
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    junk = mavlink_junk(rng, total_bytes, [mav.heartbeat_encode(2, 3, 0, 0, 4).pack(mav)])
    o0, i0, sent = bridge.stats.sent.get("ODOMETRY", 0), bridge.pipeline.stats.imu, 0
    steps = 200
    for k in range(steps):
        piece = junk[k * len(junk) // steps:(k + 1) * len(junk) // steps]
        try:
            sent += conn.send(piece)
        except BlockingIOError:
            pass
        drive(bridge, clock, seconds / steps)
        try:
            conn.recv(1 << 20)
        except BlockingIOError:
            pass
    result = {"sent": sent, "imu": bridge.pipeline.stats.imu - i0, "imu_expected": round(seconds * 819.2),
              "odometry": bridge.stats.sent["ODOMETRY"] - o0, "bad_frames": bridge.stats.bad_frames}
    conn.close()
    server.close()
    link.close()
    return result


def run_param_storm(gcs, bridge, clock, messages: int, seed: int = 4) -> dict:
    """Send a storm from ``gcs``; every 20 messages, count parameters the filter holds outside the schema."""
    import math

    from mavnav.estimator.params import get_value, param_schema
    from tests.mavnav.bridge.harness import drive

    rng = random.Random(seed)
    specs = list(param_schema())
    counts = {"valid": 0, "invalid": 0, "wrong target": 0, "bad_seen": 0}
    for k in range(messages):
        category, target, name, value = storm_param_set(rng, specs, k)
        counts[category] += 1
        gcs.mav.param_set_send(*target, name, value, 9)      # REAL32
        if k % 20 == 0:
            drive(bridge, clock, 0.05, peers=[gcs], pump_every_s=0.01)
            counts["bad_seen"] += sum(not (math.isfinite(v := get_value(bridge.ekf.params, s)) and s.min <= v <= s.max)
                                      for s in specs)
    drive(bridge, clock, 0.5, peers=[gcs], pump_every_s=0.01)
    return counts
