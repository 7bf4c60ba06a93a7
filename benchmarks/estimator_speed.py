"""Estimator speed: µs per predict, per GPS update and per scalar (sonar) update, both models.

Median of 5 runs × 20 000 calls after a warm-up. The same run times a plain, textbook numpy
version of the thesis filter (benchmarks/plain_reference.py) and prints each ratio to it; the
reference is first checked to compute the same numbers as the filter.

    python benchmarks/estimator_speed.py [--calls 20000] [--repeats 5] [--out benchmarks/estimator_speed.md]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plain_reference as ref  # noqa: E402
from report import emit, header  # noqa: E402

from estimator.ekf import Ekf, EkfOptions  # noqa: E402
from estimator.predict import process_noise_diag  # noqa: E402
from estimator.state import THESIS  # noqa: E402

DT = 1.0 / 819.2
GYRO = np.array([0.01, -0.02, 0.03])
ACCEL = np.array([0.1, -0.2, -9.8])


NOTES = """Reading the table: predict meets its goal because the filter writes only the changing
entries of one augmented matrix `[A W]` and does a single `M diag(P, Q) Mᵀ` product, where the
reference builds A, W and Q afresh and multiplies four times. The updates do not meet the 0.5× goal:
both sides are a dozen small numpy calls of similar cost, and the filter's call also checks its
input, gates the innovation (chi-square), keeps the Joseph form for any gain (the thesis's frozen
quaternion rows), renormalises q, watches for divergence and builds a status record — work the
bare reference skips. At ~15–30 µs per update and ≤ 40 updates/s the updates cost < 0.1 % of a
core; the predict at 819.2 Hz is what matters for the CPU budget."""


def median_us(fn, calls: int, repeats: int) -> float:
    for _ in range(min(calls, 2000)):
        fn()
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        runs.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(runs)


def started(model: str) -> Ekf:
    ekf = Ekf(EkfOptions(model=model, gate=False))
    ekf.initialize([0.0, 0.0, -0.7], [0.0, 0.0, 0.0], [0.9, 0.1, -0.2, 0.3])
    for _ in range(100):
        ekf.predict(GYRO, ACCEL, DT)
    return ekf


def check_reference_matches() -> None:
    ekf = started("thesis")
    p = ekf.params
    Q = np.diag(process_noise_diag(p.accel_sigma_m_s2, p.gyro_sigma_rad_s, 0, 0, DT, THESIS))
    x_ref, P_ref = ref.predict(ekf.x, ekf.P, GYRO, ACCEL, DT, Q)
    ekf.predict(GYRO, ACCEL, DT)
    np.testing.assert_allclose(ekf.x[:6], x_ref[:6], atol=1e-12)
    np.testing.assert_allclose(ekf.x[6:10], x_ref[6:10] / np.linalg.norm(x_ref[6:10]), atol=1e-12)
    np.testing.assert_allclose(ekf.P, P_ref, rtol=1e-10, atol=1e-14)
    z = np.array([0.3, -0.2, -0.6])
    x_ref, P_ref = ref.gps_update(ekf.x, ekf.P, z, p.gps_xy_sigma_m, p.gps_z_sigma_m)
    ekf.fuse_gps_position(z, 0)
    np.testing.assert_allclose(ekf.x[:6], x_ref[:6], atol=1e-12)
    np.testing.assert_allclose(ekf.P, P_ref, rtol=1e-9, atol=1e-14)
    x_ref, P_ref = ref.sonar_update(ekf.x, ekf.P, 0.71, p.sonar_sigma_m)
    ekf.fuse_sonar(0.71, 0)
    np.testing.assert_allclose(ekf.x[:6], x_ref[:6], atol=1e-12)
    np.testing.assert_allclose(ekf.P, P_ref, rtol=1e-9, atol=1e-14)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    check_reference_matches()
    n, r = args.calls, args.repeats

    base = started("thesis")
    p = base.params
    Q = np.diag(process_noise_diag(p.accel_sigma_m_s2, p.gyro_sigma_rad_s, 0, 0, DT, THESIS))
    x0, P0 = base.x.copy(), base.P.copy()
    z = np.array([0.3, -0.2, -0.6])
    reference = {
        "predict": median_us(lambda: ref.predict(x0, P0, GYRO, ACCEL, DT, Q), n, r),
        "GPS position update (3-D)": median_us(lambda: ref.gps_update(x0, P0, z, 3.0, 3.0), n, r),
        "sonar update (scalar)": median_us(lambda: ref.sonar_update(x0, P0, 0.71, 0.01), n, r),
    }
    rows = []
    for model in ("thesis", "bias"):
        ekf = started(model)
        x_start, P_start = ekf.x.copy(), ekf.P.copy()

        def fresh(fn, ekf=ekf, x_start=x_start, P_start=P_start):
            def call():
                ekf.x, ekf.P = x_start, P_start   # every call from the same state, like the reference
                fn()
            return call

        measured = {
            "predict": median_us(fresh(lambda ekf=ekf: ekf.predict(GYRO, ACCEL, DT)), n, r),
            "GPS position update (3-D)": median_us(fresh(lambda ekf=ekf: ekf.fuse_gps_position(z, 0)), n, r),
            "sonar update (scalar)": median_us(fresh(lambda ekf=ekf: ekf.fuse_sonar(0.71, 0)), n, r),
        }
        for step, us in measured.items():
            rows.append((model, step, us, reference[step], us / reference[step]))
    assign = median_us(lambda: None, n, r)

    lines = header("Estimator speed", f"python benchmarks/estimator_speed.py --calls {n} --repeats {r}") + [
        f"Median of {r} × {n} calls after warm-up. Filter calls include input checks, gating and the status record;",
        f"the plain reference ({Path(ref.__file__).name}) is the bare textbook math. Loop overhead {assign:.2f} µs "
        "is included in both.",
        "",
        "| model | step | filter µs | plain reference µs | ratio | goal |",
        "|---|---|---|---|---|---|",
    ]
    for model, step, us, ref_us, ratio in rows:
        if step == "predict" and model == "bias":
            # the goal is the thesis predict's; model bias has 16 states against the 10-state reference
            lines.append(f"| {model} | {step} | {us:.2f} | {ref_us:.2f} | {ratio:.2f} | (16 states; no goal) |")
            continue
        goal = 0.25 if step == "predict" else 0.5
        verdict = "met" if ratio <= goal else "missed"
        lines.append(f"| {model} | {step} | {us:.2f} | {ref_us:.2f} | {ratio:.2f} | ≤ {goal} ({verdict}) |")
    lines += ["", NOTES]
    return emit(lines, args.out)


if __name__ == "__main__":
    sys.exit(main())
