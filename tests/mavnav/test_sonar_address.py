import argparse

from mavnav.commands import sonar_address_cmd
from mavnav.drivers.clock import SteppedClock
from mavnav.sitl.devices.mb1242 import FakeMb1242


def args(repo, new, yes=False):
    return argparse.Namespace(new=new, config=str(repo / "config" / "hardware.toml"), yes=yes)


def test_asks_and_changes_only_when_confirmed(repo, capsys):
    fake = FakeMb1242(SteppedClock(0))
    assert sonar_address_cmd.run(args(repo, 226), open_bus=lambda path: fake, ask=lambda p: "n") == 1
    assert fake.address == 0x70
    prompts = []
    assert sonar_address_cmd.run(args(repo, 226), open_bus=lambda path: fake,
                                 ask=lambda p: prompts.append(p) or "y") == 0
    assert fake.address == 0x71 and "224 (0x70) to 226" in prompts[0]
    assert "sonar.address = 0x71" in capsys.readouterr().out


def test_refuses_invalid_addresses_before_asking(repo, capsys):
    for bad in (80, 164, 170, 0, 225):
        assert sonar_address_cmd.run(args(repo, bad), ask=lambda p: 1 / 0) == 2
    assert "refuses" in capsys.readouterr().err


def test_missing_bus_is_a_clear_error(repo, capsys):
    assert sonar_address_cmd.run(args(repo, 226, yes=True)) == 1
    assert "/dev/i2c-1: not found" in capsys.readouterr().err
