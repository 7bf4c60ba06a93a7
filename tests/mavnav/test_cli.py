import subprocess
import sys

from mavnav.cli import main

SUBCOMMANDS = ("run", "sitl", "replay", "import", "compare", "allan", "plot", "params", "config")


def test_python_m_mavnav_help_lists_subcommands(repo):
    out = subprocess.run([sys.executable, "-m", "mavnav", "--help"], capture_output=True, text=True,
                         cwd=repo, check=True).stdout
    for name in SUBCOMMANDS:
        assert name in out


def test_config_check_passes_and_fails(repo, tmp_path, capsys):
    assert main(["config", "check", str(repo / "config" / "hardware.toml")]) == 0
    assert "imu.spi_device = '/dev/spidev1.0'" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("[sonar]\naddress = 300\n")
    assert main(["config", "check", str(bad)]) == 1
    assert "sonar.address = 300: expected a value from 8 to 119" in capsys.readouterr().out


def test_run_link_overrides(repo, capsys):
    import argparse

    from mavnav.commands.run_cmd import link_urls
    from mavnav.config import load_config
    config = load_config(repo / "config" / "hardware.toml")
    ns = argparse.Namespace(autopilot=None, gcs=None)
    assert link_urls(config, ns) == [u for u in (config.mavlink.autopilot, config.mavlink.gcs) if u]
    ns = argparse.Namespace(autopilot="udpout:127.0.0.1:14580", gcs="")
    assert link_urls(config, ns) == ["udpout:127.0.0.1:14580"]
    assert main(["run", "--config", str(repo / "config" / "hardware.toml"), "--autopilot", "udp:x:1"]) == 1
    assert "link 'udp:x:1': expected" in capsys.readouterr().err
