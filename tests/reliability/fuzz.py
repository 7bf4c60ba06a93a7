"""Fuzz drivers and links with mutated and random input; shared by the tests and the report."""

from __future__ import annotations

import random

from drivers import nmea
from drivers.clock import SteppedClock
from drivers.ls20031 import Ls20031
from sitl.devices.ls20031 import FakeLs20031, FakeSerialLink, TrueFix, format_epoch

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
