"""kill -9 at random moments during parameter writes and during recording."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from mavnav.bridge.param_store import load_values
from mavnav.logs.tlog import read_tlog

REPO = Path(__file__).resolve().parents[2]


def _start(code: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def _wait_for(path: Path, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.005)


def kill_params_writer(tmp: Path, trials: int, seed: int = 1) -> dict:
    """A process rewriting the params file in a loop, killed at random moments."""
    rng = random.Random(seed)
    path = tmp / "params.toml"
    code = textwrap.dedent(f"""
        import itertools
        from mavnav.bridge.param_store import save_values
        for i in itertools.count():
            save_values({str(path)!r}, {{"EKF_GPS_XY_SIG": 1.0 + i % 7, "EKF_SONAR_SIG": 0.01 * (1 + i % 5)}})
    """)
    readable = 0
    for _ in range(trials):
        proc = _start(code)
        _wait_for(path, 20.0)
        time.sleep(rng.uniform(0.0, 0.05))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        values = load_values(path)
        readable += set(values) == {"EKF_GPS_XY_SIG", "EKF_SONAR_SIG"}
    return {"trials": trials, "readable": readable}


def kill_recorder(tmp: Path, trials: int, seed: int = 2) -> dict:
    """``mavnav sitl --record`` killed at random moments; every file must replay to its last frame."""
    rng = random.Random(seed)
    ok, frames = 0, []
    for k in range(trials):
        path = tmp / f"rec{k}.tlog"
        code = textwrap.dedent(f"""
            from mavnav.cli import main
            main(["sitl", "--scenario", "hover", "--speedup", "max", "--gcs", "", "--quiet", "--record", {str(path)!r}])
        """)
        proc = _start(code)
        _wait_for(path, 30.0)
        time.sleep(rng.uniform(1.0, 3.0))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        n = sum(1 for _ in read_tlog(path))
        frames.append(n)
        ok += n > 0 or path.stat().st_size < 4096    # nothing flushed yet is allowed; a broken read is not
    return {"trials": trials, "replayable": ok, "frames_min": min(frames), "frames_max": max(frames)}
