"""``mavnav batch``: the same table from a local process pool, in-process, and a Dask LocalCluster.

The cluster is real (distributed's LocalCluster: a scheduler and two worker processes on
127.0.0.1, jobs pickled to them over TCP); the jobs are real SITL runs and real replays.
"""

from __future__ import annotations

import csv

import pytest

from mavnav.cli import main
from mavnav.config import load_config
from mavnav.sitl.runner import SitlOptions, SitlRun
from tests.mavnav.bridge.harness import config_copy


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    """A short SITL record (sensors, our outputs and the truth as reference)."""
    tmp = tmp_path_factory.mktemp("batch")
    config_path = config_copy(tmp)
    path = tmp / "hover.tlog"
    sim = SitlRun(load_config(config_path), SitlOptions("hover", 6.0, 0.0, 2, gcs="", status=False, record=str(path)))
    try:
        sim.run()
    finally:
        sim.close()
    return config_path, path


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, memory_limit="1GiB") as c:
        yield c


def table(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def batch(tmp_path, name, args):
    out = tmp_path / name
    assert main(["batch", *args, "-o", str(out)]) == 0
    return table(out)


def test_local_pool_and_dask_cluster_give_the_same_table(record, cluster, tmp_path, capsys):
    config_path, log = record
    replay_args = ["replay", str(log), str(log), "--preset", "allan-density,empirical", "--config", str(config_path)]
    sitl_args = ["sitl", "--scenario", "rest-thesis", "--seeds", "1-3", "--duration", "3", "--config",
                 str(config_path)]
    # (arguments, rows, first error column, distinct rows: 2 presets of one log twice; 3 seeds)
    for args, n, first, distinct in ((replay_args, 4, 3, 2), (sitl_args, 3, 4, 3)):
        pool = batch(tmp_path, "pool.csv", [*args, "--workers", "2"])
        alone = batch(tmp_path, "alone.csv", [*args, "--workers", "1"])
        dask = batch(tmp_path, "dask.csv", [*args, "--scheduler", cluster.scheduler_address])
        assert len(pool) == n + 1
        assert pool == alone == dask
        numbers = [float(v) for row in pool[1:] for v in row[first:first + 6]]
        assert all(0 < v < 50 for v in numbers)     # real errors, not NaN or zeros
        assert len({tuple(r[first:]) for r in pool[1:]}) == distinct   # not copies of one run
    assert "dask scheduler tcp://127.0.0.1" in capsys.readouterr().err


def test_a_failing_job_is_named_and_fails_the_command(record, capsys):
    config_path, log = record
    assert main(["batch", "replay", str(log), "--set", "EKF_GPS_XY_SIG=-1", "--config", str(config_path),
                 "--workers", "2"]) == 1
    err = capsys.readouterr().err
    assert "hover.tlog" in err and "EKF_GPS_XY_SIG" in err


def test_unreachable_scheduler_is_a_clear_error(record, capsys):
    config_path, log = record
    assert main(["batch", "replay", str(log), "--config", str(config_path), "--scheduler",
                 "tcp://127.0.0.1:9", "--scheduler-timeout", "1"]) == 1
    assert "cannot connect" in capsys.readouterr().err
