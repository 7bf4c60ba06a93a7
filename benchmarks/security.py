"""Security figures for benchmarks/RELIABILITY.md (issue 17): signing, amplification, bounds, logs.

    python benchmarks/security.py [--log-cases 1000] [--param-sets 120000] [--kills 100] [--out FILE]

With ``--out`` only the ``## Security`` section of that file is replaced (the other sections come
from benchmarks/reliability.py, which calls :func:`section_security` too). Each row runs the
same code as the tests in tests/mavnav/bridge/test_signing.py, test_links.py, test_bounds.py and
tests/reliability/, with the full counts; each also shows what the old behaviour gives where
that can be run (pymavlink's own parser for the signing rows).
"""

from __future__ import annotations

import argparse
import gc
import os
import socket
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MAVNAV_STATE_DIR", tempfile.mkdtemp(prefix="mavnav-security-state-"))
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402
from report import header  # noqa: E402
from security_more import row_param_wreck, row_signing_kills, rows_tools  # noqa: E402

from mavnav.bridge.links import open_link  # noqa: E402
from mavnav.bridge.signing import TIMESTAMP_MAX, SigningError, load_signing_key, write_signing_key  # noqa: E402
from tests.mavnav.bridge.harness import drive, free_udp_port, gcs_bridge, make_bridge  # noqa: E402
from tests.mavnav.bridge.test_signing import raw_frame, two_links  # noqa: E402
from tests.reliability.log_fuzz import fuzz_logs  # noqa: E402

REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


def tmp() -> Path:
    return Path(tempfile.mkdtemp())


def forged_frame(link_id: int) -> bytes:
    forger = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    forger.signing.secret_key, forger.signing.sign_outgoing = os.urandom(32), True
    forger.signing.link_id, forger.signing.timestamp = link_id, TIMESTAMP_MAX - 1
    return forger.param_set_encode(1, 191, b"EKF_SONAR_SIG", 0.09, REAL32).pack(forger)


def row_lockout() -> list[str]:
    """Forged frames stamped 2⁴⁸−1, then the real GCS: ours vs pymavlink 2.4.50's own parser."""
    key, autopilot, gcs, clock, bridge = two_links(tmp())
    gcs.conn.setup_signing(key, sign_outgoing=True)
    drive(bridge, clock, 0.3, peers=[autopilot, gcs], pump_every_s=0.01)
    n, locked = 100, 0
    for k in range(n):
        bridge.on_link_data(bridge.links[1], forged_frame(gcs.mav.signing.link_id))
        before = bridge.params.accepted
        gcs.mav.param_set_send(1, 191, b"EKF_SONAR_SIG", 0.02 + 0.0001 * k, REAL32)
        drive(bridge, clock, 0.02, peers=[autopilot, gcs], pump_every_s=0.005)
        locked += bridge.params.accepted == before
    # the same sequence into pymavlink's parser holding the key
    victim = mavlink2.MAVLink(None)
    victim.robust_parsing = True
    victim.signing.secret_key = key
    victim.parse_buffer(forged_frame(gcs.mav.signing.link_id))
    real = gcs.mav.param_set_encode(1, 191, b"EKF_SONAR_SIG", 0.05, REAL32).pack(gcs.mav)
    pymavlink_ok = any(m.get_type() == "PARAM_SET" for m in victim.parse_buffer(real) or [])
    for p in (autopilot, gcs):
        p.close()
    return [f"| forged frames stamped 2⁴⁸−1 (wrong key, the GCS's own stream), each followed by the real GCS's "
            f"signed PARAM_SET, {n} rounds | **{locked} lockouts** (pymavlink 2.4.50's parser: "
            f"{'not locked out' if pymavlink_ok else 'locked out after one frame'}) |"]


def row_bypass() -> list[str]:
    """Unsigned frames from the GCS link (signing required): how many reach the autopilot link."""
    key, autopilot, gcs, clock, bridge = two_links(tmp())
    drive(bridge, clock, 0.3, peers=[autopilot, gcs], pump_every_s=0.01)
    autopilot.received.clear()
    sent = 0
    for k in range(300):
        hb = bytearray(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs.mav))
        hb[-1] ^= 0xFF
        frames = (raw_frame(11001, bytes([k % 256]) * 40),          # ArduPilot DEVICE_OP_WRITE
                  raw_frame(42424, b"\x02" * 10),
                  gcs.mav.param_set_encode(1, 1, b"ARMING_CHECK", 0.0, REAL32).pack(gcs.mav),
                  gcs.mav.command_long_encode(1, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0).pack(gcs.mav),
                  bytes(hb))                                            # allowed unsigned, broken CRC
        for frame in frames:
            bridge.on_link_data(bridge.links[1], frame)
            sent += 1
        if k % 30 == 0:
            drive(bridge, clock, 0.02, peers=[autopilot, gcs], pump_every_s=0.01)
    drive(bridge, clock, 0.3, peers=[autopilot, gcs], pump_every_s=0.01)
    autopilot.drain(0.2)
    through = [m for m in autopilot.received if m.get_srcSystem() in (0, 255)]
    for p in (autopilot, gcs):
        p.close()
    return [f"| unsigned frames from the GCS link with `gcs_sign = \"required\"`: unknown ids (DEVICE_OP_WRITE, "
            f"42424, no valid CRC), PARAM_SET and COMMAND_LONG for the autopilot, HEARTBEAT with a broken CRC; "
            f"{sent} frames | **{len(through)} forwarded** to the autopilot link |"]


def row_amplification() -> list[str]:
    port = free_udp_port()
    link = open_link(f"udpin:127.0.0.1:{port}")
    clock, _, bridge = make_bridge(tmp(), [link])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    good = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    cut = good.heartbeat_encode(6, 8, 0, 0, 4).pack(good)[:-3]
    sent = received = 0
    for _ in range(100):                                  # 10 s: junk and cut frames, 10 per second
        for data in (b"\x00", b"\xfd", cut, os.urandom(64)):
            sock.sendto(data, ("127.0.0.1", port))
            sent += len(data)
        drive(bridge, clock, 0.1, pump_every_s=0.02)
        while True:
            try:
                received += len(sock.recv(65536))
            except BlockingIOError:
                break
    sock.close()
    link.close()
    return [f"| `udpin`: an address that never sent a valid frame sends junk, lone magic bytes and cut frames "
            f"for 10 s | **bytes out / bytes in = {received}/{sent} = {received / sent:.2f}** "
            f"(issue 17 measured ≈ 100 KB back for one byte before); {link.stats.refused_datagrams} datagrams "
            f"refused |"]


def row_memory(param_sets: int) -> list[str]:
    with gcs_bridge(tmp()) as (gcs, link, clock, bridge):
        drive(bridge, clock, 1.5)
        mav = gcs.mav
        warm = [mav.param_set_encode(1, 191, b"EKF_SONAR_SIG", 500.0 + k, REAL32).pack(mav) for k in range(2000)]
        for frame in warm:                               # caches and queues at their bounds first
            bridge.on_link_data(link, frame)
        gc.collect()
        tracemalloc.start()
        before = tracemalloc.get_traced_memory()[0]
        t0 = time.perf_counter()
        for k in range(param_sets):
            name = b"EKF_SONAR_SIG" if k % 2 else b"NO_SUCH_%07d" % k       # bad values and unknown names
            bridge.on_link_data(link, mav.param_set_encode(1, 191, name, 1000.0 + k, REAL32).pack(mav))
            if k % 5000 == 0:
                bridge.tick()
        gc.collect()
        growth = tracemalloc.get_traced_memory()[0] - before
        tracemalloc.stop()
        wall = time.perf_counter() - t0
        queued = len(bridge.texts)
        memory = bridge.texts.memory_size()
        refused = bridge.params.refused - len(warm)
    return [f"| {param_sets} distinct bad PARAM_SETs (out-of-bounds values and unknown names) | "
            f"**Python heap growth {growth / 1e6:.3f} MB** (goal ≤ 1); {refused} refused; STATUSTEXT queue {queued} "
            f"(≤ 20), repeat memory {memory} texts (≤ 256); {wall:.0f} s |"]


def rows_logs(cases: int) -> list[str]:
    if not SHARED.is_dir():
        return ["| fuzzed logs | ../shared/data absent: not run |"]
    out = []
    for fmt, what in (("tlog", "tlog (`mavnav replay`)"), ("ulog", "PX4 ULog (`mavnav import`)"),
                      ("dataflash", "ArduPilot DataFlash (`mavnav import`)"),
                      ("nmea", "NMEA capture (`mavnav import`)")):
        t0 = time.perf_counter()
        r = fuzz_logs(SHARED, tmp() / fmt, fmt, cases)
        out.append(f"| {cases} cut/corrupted copies of real {what} | **{r['traceback']} tracebacks**, "
                   f"{r['hang']} hangs, {r['messy']} unclear exits; {r['error']} one-line errors, {r['ok']} read "
                   f"(damage that left a readable log); {time.perf_counter() - t0:.0f} s |")
    return out


def rows_key_file() -> list[str]:
    d = tmp()
    write_signing_key(d / "key", "pass phrase")
    os.chmod(d / "key", 0o644)
    try:
        load_signing_key(d / "key")
        readable = "accepted (wrong)"
    except SigningError:
        readable = "refused, with the chmod 600 to run"
    os.symlink(d / "key", d / "link")
    try:
        load_signing_key(d / "link")
        link = "followed (wrong)"
    except SigningError:
        link = "refused (O_NOFOLLOW)"
    return [f"| key file readable by group/others | {readable} |", f"| key file that is a symlink | {link} |"]


def rows_params_file(kills: int) -> list[str]:
    """kill -9 while saving, and saves that hit a full disk: the file must always load."""
    import random
    import resource
    import signal

    from mavnav.bridge.param_store import load_values, save_values
    from tests.reliability.persistence import kill_params_writer

    k = kill_params_writer(tmp(), kills)
    rng = random.Random(3)
    path = tmp() / "params.toml"
    good = {"EKF_GPS_XY_SIG": 1.5, "EKF_SONAR_SIG": 0.02}
    save_values(path, good)
    failed = intact = 0
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    for trial in range(kills):
        resource.setrlimit(resource.RLIMIT_FSIZE, (rng.randrange(1, 60), hard))   # the disk fills mid-write
        try:
            save_values(path, {"EKF_GPS_XY_SIG": 2.0 + trial, "EKF_SONAR_SIG": 0.03})
        except OSError:
            failed += 1
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        intact += load_values(path) == good and not list(path.parent.glob(".*.tmp"))
    signal.signal(signal.SIGXFSZ, old)
    return [f"| params file: a writer killed with SIGKILL at random moments, {k['trials']} times | "
            f"**{k['trials'] - k['readable']} invalid** ({k['readable']} loaded whole) |",
            f"| params file: saves that hit a full disk (RLIMIT_FSIZE, EFBIG) part-way, {kills} times | "
            f"**{kills - intact} invalid**: {failed} saves failed, the old file loaded unchanged each time, "
            f"no temp file left |"]


def section_security(log_cases: int = 1000, param_sets: int = 120_000, kills: int = 100) -> list[str]:
    lines = ["## Security", "",
             "Command: `python benchmarks/security.py "
             f"--log-cases {log_cases} --param-sets {param_sets} --kills {kills}` "
             "(also run by benchmarks/reliability.py)  ",
             "| check | result |", "|---|---|"]
    for part in (row_lockout, row_bypass, row_amplification, lambda: row_memory(param_sets),
                 lambda: rows_logs(log_cases), lambda: rows_tools(log_cases / 1000), lambda: rows_params_file(kills),
                 lambda: row_signing_kills(kills), row_param_wreck, rows_key_file):
        t0 = time.perf_counter()
        lines += part()
        print(lines[-1], f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return lines


def replace_section(path: Path, section: list[str]) -> None:
    """Put ``section`` in place of the file's ``## Security`` section (appended if there is none)."""
    text = path.read_text() if path.exists() else "\n".join(header("Reliability", "see each section")) + "\n"
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if line.strip() == "## Security"), None)
    if start is None:
        lines += [""] + section
    else:
        end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
        lines[start:end] = section + [""]
    path.write_text("\n".join(lines) + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log-cases", type=int, default=1000)
    parser.add_argument("--param-sets", type=int, default=120_000)
    parser.add_argument("--kills", type=int, default=100)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    section = section_security(args.log_cases, args.param_sets, args.kills)
    machine = header("x", "x")[3]
    section[3:3] = [machine, f"Date: {time.strftime('%Y-%m-%d')}", ""]
    print("\n".join(section))
    if args.out:
        replace_section(args.out, section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
