"""The wheel as a new user gets it: built from the source tree, installed (no extras) into a fresh
venv outside the repository, and run from a folder that is not the repository (issue 12).

Needs the package registry for the dependencies (pip's cache makes reruns quick). Marked
``packaging`` so the Python 3.10 run of ``make test`` can leave it to the main run.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

pytestmark = pytest.mark.packaging
IGNORE = shutil.ignore_patterns(".git", ".venv*", "__pycache__", "*.egg-info", "build", "dist", ".pytest_cache",
                                ".ruff_cache", ".hypothesis", "*.tlog")


def run(cmd, cwd, check=True, timeout=600):
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if check and done.returncode != 0:
        raise AssertionError(f"{cmd} exited {done.returncode}:\n{done.stdout}\n{done.stderr}")
    return done


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv bin folder, a work folder outside the repo, installed size in MB)."""
    repo = Path(__file__).resolve().parents[1]
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "source"                  # a copy: building writes build/ and *.egg-info into the tree
    shutil.copytree(repo, source, ignore=IGNORE)
    run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(tmp / "dist"),
         str(source)], cwd=tmp)
    wheel = next((tmp / "dist").glob("mavnav-*.whl"))
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=True)
    bin_dir = env_dir / "bin"
    run([str(bin_dir / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check", str(wheel)], cwd=tmp)
    work = tmp / "elsewhere"
    work.mkdir()
    size = sum(p.stat().st_size for p in env_dir.rglob("*") if p.is_file() and not p.is_symlink()) / 1e6
    return bin_dir, work, size


def test_the_installed_tool_runs_outside_the_repository(installed, state_dir):
    bin_dir, work, _ = installed
    from mavnav import __version__

    assert run([str(bin_dir / "mavnav"), "--version"], work).stdout.strip() == f"mavnav {__version__}"
    checked = run([str(bin_dir / "mavnav"), "config", "check", "hardware"], work).stdout
    assert "site-packages/mavnav/config_files/hardware.toml: OK" in checked
    assert "site-packages/mavnav/config_files/noise/allan-density.toml" in checked
    sitl = run([str(bin_dir / "mavnav"), "sitl", "--scenario", "rest", "--duration", "5", "--speedup", "max",
                "--gcs", "", "--quiet"], work).stdout
    assert "Errors versus truth (rest" in sitl and "down position m" in sitl
    init = run([str(bin_dir / "mavnav"), "config", "init", "mine"], work)
    assert (work / "mine" / "noise" / "datasheet.toml").is_file(), init.stdout
    assert list(work.glob("*.toml")) == [] and not state_dir.exists()      # no PARAM_SET: nothing written


def test_one_import_root_and_no_log_tool_dependencies(installed):
    bin_dir, work, size = installed
    python = str(bin_dir / "python")
    assert run([python, "-c", "import mavnav.estimator, mavnav.drivers, mavnav.sitl"], work).returncode == 0
    for generic in ("drivers", "estimator", "sitl", "config"):
        failed = run([python, "-c", f"import {generic}"], work, check=False)
        assert failed.returncode != 0 and "ModuleNotFoundError" in failed.stderr, generic
    listed = {line.split("==")[0].lower() for line in run([python, "-m", "pip", "freeze"], work).stdout.split()}
    assert {"numpy", "pymavlink", "pyserial", "pynmea2", "pymap3d"} <= listed
    assert not listed & {"scipy", "matplotlib", "allantools", "pyulog", "pytest", "sphinx"}, listed
    print(f"core install: {size:.0f} MB")


def test_a_command_that_needs_an_extra_says_which_in_one_line(installed):
    bin_dir, work, _ = installed
    (work / "some.ulg").write_bytes(b"ULog\x01\x12\x35")
    done = run([str(bin_dir / "mavnav"), "import", "some.ulg", "-o", "some.tlog"], work, check=False)
    assert done.returncode == 2, done
    assert done.stderr.strip().splitlines() == [
        "mavnav import: needs pyulog, an optional dependency: pip install 'mavnav[logs]'"]
