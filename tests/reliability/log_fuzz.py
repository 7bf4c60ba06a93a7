"""Fuzz the log readers with cut and corrupted copies of real logs, through the CLI as a user runs it.

Each case: take a real file from ../shared/data (cut to its first ``BASE_BYTES`` so a case takes
milliseconds, not seconds), damage it (cut short, flipped bits, a zeroed or random block, a
duplicated block, a byte dropped), write it to a scratch folder and run ``mavnav replay`` (tlog) or
``mavnav import`` (ULog, DataFlash, NMEA). The outcome is ``ok`` (exit 0), ``error`` (exit != 0
with one ``error:`` line), ``traceback`` (an exception escaped the command), ``messy`` (non-zero
exit without a one-line message) or ``hang`` (still running after ``CASE_TIMEOUT_S``).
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
