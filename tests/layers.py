"""The layer rules of DESIGN.md, checked on source files by their import statements (AST).

Every package installs under the one import root ``mavnav`` (the top-level folders ``drivers/``,
``estimator/`` and ``sitl/`` become ``mavnav.drivers``, ``mavnav.estimator`` and ``mavnav.sitl``), so an
import is placed in a layer by its dotted name:

- ``drivers`` and ``estimator`` never import each other (nor the application).
- Nothing imports ``sitl`` except ``sitl`` itself, tests, and the CLI's sitl command.
- The live bridge (``mavnav/bridge``) never imports the log tools (``mavnav/logs``).
- ``estimator`` imports no I/O module (serial, socket, spidev, smbus2, pymavlink, ...).
- Only ``drivers/linux.py`` imports spidev, smbus2, serial or gpiod.
- Nothing imports a bare ``drivers``, ``estimator`` or ``sitl``: those names are not installed.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGES = ("mavnav", "drivers", "estimator", "sitl")
SITL_ALLOWED = ("mavnav/commands/sitl_cmd.py",)
IO_MODULES = ("serial", "socket", "spidev", "smbus2", "pymavlink", "selectors", "asyncio", "subprocess",
              "time", "os", "io", "pathlib", "tomllib", "tomli")
DEVICE_MODULES = ("spidev", "smbus2", "serial", "gpiod")
APPLICATION = ("mavnav", "bridge", "logs")
UNINSTALLED = ("drivers", "estimator", "sitl")
FORBIDDEN = {
    "drivers": ("estimator", "sitl") + APPLICATION,
    "estimator": ("drivers", "sitl") + APPLICATION + IO_MODULES,
    "mavnav": ("sitl",),
    "bridge": ("sitl", "logs"),
    "logs": ("sitl",),
}
SUBPACKAGE_LAYERS = ("drivers", "estimator", "sitl", "bridge", "logs")


def layer_of(module: str) -> str:
    """The layer of an absolute module name: ``mavnav.estimator.ekf`` → ``estimator``,
    ``mavnav.bridge.links`` → ``bridge``, ``mavnav.config`` → ``mavnav``, ``numpy.linalg`` → ``numpy``;
    a bare ``drivers``/``estimator``/``sitl`` → ``uninstalled:drivers`` (and so on)."""
    parts = module.split(".")
    if parts[0] == "mavnav":
        return parts[1] if len(parts) > 1 and parts[1] in SUBPACKAGE_LAYERS else "mavnav"
    if parts[0] in UNINSTALLED:
        return f"uninstalled:{parts[0]}"
    return parts[0]


def imported_modules(path: Path) -> set[str]:
    """Layers of every module ``path`` imports (absolute imports only; ``from mavnav import x`` counts
    as importing ``mavnav.x``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(layer_of(alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "mavnav":
                names.update(layer_of(f"mavnav.{alias.name}") for alias in node.names)
            else:
                names.add(layer_of(node.module))
    return names


def layer_of_file(rel: str) -> str:
    """The layer a source file belongs to, from its repository path."""
    parts = rel.split("/")
    if parts[0] == "mavnav" and len(parts) > 2 and parts[1] in ("bridge", "logs"):
        return parts[1]
    return parts[0]


def violations(root: Path) -> list[str]:
    """Every broken layer rule under ``root``, as ``file: imports X`` lines."""
    found = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            imports = imported_modules(path)
            banned = set(FORBIDDEN.get(layer_of_file(rel), ()))
            if rel in SITL_ALLOWED:
                banned.discard("sitl")
            if rel != "drivers/linux.py":
                banned.update(DEVICE_MODULES)
            for name in sorted(imports & banned):
                found.append(f"{rel}: imports {name}")
            for name in sorted(n for n in imports if n.startswith("uninstalled:")):
                found.append(f"{rel}: imports {name.split(':')[1]} (not installed; use mavnav.{name.split(':')[1]})")
    return found
