import shutil
import textwrap

from tests.layers import PACKAGES, violations


def test_repository_keeps_its_layers(repo):
    assert violations(repo) == []


def _copy_packages(repo, tmp_path):
    for package in PACKAGES:
        shutil.copytree(repo / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))


def test_a_forbidden_import_is_caught(repo, tmp_path):
    _copy_packages(repo, tmp_path)
    (tmp_path / "estimator" / "leaky.py").write_text("import socket\nfrom mavnav.drivers.clock import Clock\n")
    (tmp_path / "drivers" / "cross.py").write_text(textwrap.dedent("""
        def f():
            import mavnav.estimator.params  # a lazy import is still an import
    """))
    (tmp_path / "mavnav" / "sim.py").write_text("from mavnav.sitl import devices\n")
    (tmp_path / "mavnav" / "bridge" / "reads_logs.py").write_text("from mavnav.logs import tlog\n")
    (tmp_path / "mavnav" / "logs" / "old_name.py").write_text("import drivers.clock\n")
    (tmp_path / "drivers" / "opens.py").write_text("import serial\n")
    found = violations(tmp_path)
    assert "estimator/leaky.py: imports socket" in found
    assert "estimator/leaky.py: imports drivers" in found
    assert "drivers/cross.py: imports estimator" in found
    assert "mavnav/sim.py: imports sitl" in found
    assert "drivers/opens.py: imports serial" in found
    assert "mavnav/bridge/reads_logs.py: imports logs" in found
    assert "mavnav/logs/old_name.py: imports drivers (not installed; use mavnav.drivers)" in found


def test_the_sitl_command_may_import_sitl(repo, tmp_path):
    _copy_packages(repo, tmp_path)
    (tmp_path / "mavnav" / "commands" / "sitl_cmd.py").write_text("import mavnav.sitl\n")
    assert violations(tmp_path) == []
