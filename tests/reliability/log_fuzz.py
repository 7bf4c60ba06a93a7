"""Fuzz the log readers with cut and corrupted copies of real logs, through the CLI as a user runs it.

Each case: take a real file from ../shared/data (cut to its first ``BASE_BYTES`` so a case takes
milliseconds, not seconds), damage it (cut short, flipped bits, a zeroed or random block, a
duplicated block, a byte dropped), write it to a scratch folder and run ``mavnav replay`` (tlog) or
``mavnav import`` (ULog, DataFlash, NMEA). :func:`fuzz_tool` does the same for the tools that
read one of our records (``compare``, ``allan``, ``plot``), on a short SITL record made once, and
half of its cases keep every CRC right but make fields absurd (:func:`damage_fields`). The
outcome is ``ok`` (exit 0), ``error`` (exit != 0 with one ``error:`` line), ``traceback`` (an
exception escaped the command), ``messy`` (non-zero exit without a one-line message) or ``hang``
(still running after ``CASE_TIMEOUT_S``).
"""

from __future__ import annotations

import contextlib
import io
import random
import signal
from collections import Counter
from pathlib import Path

BASE_BYTES = {"tlog": 60_000, "ulog": 150_000, "dataflash": 200_000, "nmea": 9_000}
SOURCES = {
    "tlog": ("autopilot/arducopter-4.7-gcs-link.tlog", "autopilot/px4-1.16-companion-link.tlog"),
    "ulog": ("px4/sample_log_small.ulg", "px4/esc_status_log.ulg"),
    "dataflash": ("ardupilot/uob-2023-07-06_10-12-18.bin",),
    "nmea": ("nmea/mt3339.log", "nmea/mtk-3301.log", "nmea/mtk-3329.log"),
}
SUFFIX = {"tlog": ".tlog", "ulog": ".ulg", "dataflash": ".bin", "nmea": ".nmea"}
DAMAGE = ("cut", "flip", "zero_block", "random_block", "duplicate_block", "drop_byte", "cut_header")
CASE_TIMEOUT_S = 20.0


class _Hang(Exception):
    pass


def damage(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    kind = rng.choice(DAMAGE)
    b = bytearray(data)
    n = len(b)
    if kind == "cut":
        b = b[:rng.randrange(n)]
    elif kind == "cut_header":
        b = b[:rng.randrange(min(n, 512))]
    elif kind == "flip":
        for _ in range(rng.randint(1, 20)):
            i = rng.randrange(n)
            b[i] ^= 1 << rng.randrange(8)
    elif kind in ("zero_block", "random_block"):
        i, size = rng.randrange(n), rng.randint(1, 4096)
        fill = bytes(size) if kind == "zero_block" else bytes(rng.randrange(256) for _ in range(size))
        b[i:i + size] = fill
    elif kind == "duplicate_block":
        i, size = rng.randrange(n), rng.randint(1, 4096)
        b[i:i] = b[i:i + size]
    elif kind == "drop_byte":
        del b[rng.randrange(n)]
    return kind, bytes(b)


def run_command(argv: list[str]) -> tuple[str, str]:
    """(outcome, stderr) of ``mavnav ARGV`` run in this process."""
    from mavnav.cli import main

    err = io.StringIO()

    def expired(*_):
        raise _Hang

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, CASE_TIMEOUT_S)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(argv)
    except _Hang:
        return "hang", err.getvalue()
    except SystemExit as exc:          # argparse
        rc = exc.code
    except Exception as exc:           # noqa: BLE001 - this is what we are looking for
        return "traceback", f"{type(exc).__name__}: {exc}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    text = err.getvalue()
    if rc == 0:
        return "ok", text
    lines = [line for line in text.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error: ")]
    return ("error" if len(errors) == 1 else "messy"), text


def fuzz_logs(shared: Path, scratch: Path, fmt: str, cases: int, seed: int = 1) -> dict:
    """Run ``cases`` damaged copies of ``fmt`` logs; counts per outcome and examples of the bad ones."""
    rng = random.Random(seed)
    bases = [(shared / p).read_bytes()[:BASE_BYTES[fmt]] for p in SOURCES[fmt]]
    scratch.mkdir(parents=True, exist_ok=True)
    outcomes: Counter = Counter()
    bad: list[str] = []
    for k in range(cases):
        kind, data = damage(rng, rng.choice(bases))
        src = scratch / f"case{SUFFIX[fmt]}"
        src.write_bytes(data)
        out = scratch / "out.tlog"
        out.unlink(missing_ok=True)
        argv = (["replay", str(src), "-o", str(out)] if fmt == "tlog" else ["import", str(src), "-o", str(out)])
        outcome, text = run_command(argv)
        outcomes[outcome] += 1
        if outcome in ("traceback", "messy", "hang") and len(bad) < 10:
            bad.append(f"case {k} ({kind}): {text.strip()[:300]}")
    return {"format": fmt, "cases": cases, **{o: outcomes[o] for o in ("ok", "error", "traceback", "messy", "hang")},
            "examples": bad}


RECORD_BYTES = 120_000         # ≈ 1.5 s of a record: ODOMETRY, HIGHRES_IMU, the truth as component 1
TOOL_ARGV = {
    "compare": lambda src, out: ["compare", str(src)],
    "allan": lambda src, out: ["allan", str(src), "-o", str(out), "--sensor", "gyro"],   # one figure a case
    "plot": lambda src, out: ["plot", str(src), "-o", str(out)],
}


ODD_VALUES = (float("nan"), float("inf"), -float("inf"), 0.0, -1.0, 1e30, -1e30, 2**31 - 1, 0)


TIME_FIELDS = ("time_usec", "time_boot_ms")


def damage_fields(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    """Frames whose CRC is right but whose fields are absurd: random fields NaN, ±inf, 0, huge
    (``fields``), or one message type's time stuck at one value (``time_stuck``) or running
    backwards (``time_back``): what a buggy writer or a hand-edited log gives, past the CRC."""
    from pymavlink.dialects.v20 import common as mavlink2

    from mavnav.logs.tlog import PREFIX

    frames = list(_frames(data))
    kind = rng.choice(("fields", "time_stuck", "time_back"))
    rate = rng.choice((0.002, 0.02, 0.2))
    victim = rng.choice(sorted({m.get_type() for _, m in frames if set(TIME_FIELDS) & set(m.fieldnames)} or {""}))
    out = bytearray()
    mav = mavlink2.MAVLink(None)
    for k, (t_us, msg) in enumerate(frames):
        if kind == "fields" and rng.random() < rate:
            name, value = rng.choice(msg.fieldnames), rng.choice(ODD_VALUES)
            old = getattr(msg, name)
            try:
                setattr(msg, name, [value] * len(old) if isinstance(old, list) else type(old)(value))
            except (TypeError, ValueError, OverflowError):
                pass                             # e.g. NaN for an integer field: left as it was
        elif kind != "fields" and msg.get_type() == victim:
            name = next(f for f in TIME_FIELDS if f in msg.fieldnames)
            setattr(msg, name, 1000 if kind == "time_stuck" else max(0, 10**7 - 1000 * k))
        mav.srcSystem, mav.srcComponent = msg.get_srcSystem(), msg.get_srcComponent()
        try:
            frame = msg.pack(mav)
        except Exception:  # noqa: BLE001 - a value the field cannot hold: the frame as it was
            frame = bytes(msg.get_msgbuf())
        out += PREFIX.pack(t_us) + frame
    return kind, bytes(out)


def _frames(data: bytes):
    import tempfile

    from mavnav.logs.tlog import read_tlog

    with tempfile.NamedTemporaryFile(suffix=".tlog") as f:
        f.write(data)
        f.flush()
        yield from read_tlog(f.name)


def sitl_record(scratch: Path) -> bytes:
    """The first ``RECORD_BYTES`` of a 6 s SITL box flight's record (made once per scratch folder)."""
    path = scratch / "base.tlog"
    if not path.exists():
        outcome, text = run_command(["sitl", "--scenario", "box", "--duration", "6", "--speedup", "max",
                                     "--gcs", "", "--quiet", "--record", str(path)])
        if outcome != "ok":
            raise RuntimeError(f"the SITL record for the fuzz failed: {text}")
    return path.read_bytes()[:RECORD_BYTES]


def fuzz_tool(scratch: Path, tool: str, cases: int, seed: int = 1) -> dict:
    """Run ``cases`` damaged copies of a SITL record through ``mavnav TOOL``; as :func:`fuzz_logs`."""
    scratch.mkdir(parents=True, exist_ok=True)
    base = sitl_record(scratch)
    rng = random.Random(seed)
    outcomes: Counter = Counter()
    bad: list[str] = []
    for k in range(cases):
        kind, data = damage_fields(rng, base) if rng.random() < 0.5 else damage(rng, base)
        src = scratch / "case.tlog"
        src.write_bytes(data)
        outcome, text = run_command(TOOL_ARGV[tool](src, scratch / "out"))
        outcomes[outcome] += 1
        if outcome in ("traceback", "messy", "hang") and len(bad) < 10:
            bad.append(f"case {k} ({kind}): {text.strip()[:300]}")
    return {"format": f"record ({tool})", "cases": cases,
            **{o: outcomes[o] for o in ("ok", "error", "traceback", "messy", "hang")}, "examples": bad}
