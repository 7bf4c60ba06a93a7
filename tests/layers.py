"""The layer rules of DESIGN.md, checked on source files by their import statements (AST).

- ``drivers`` and ``estimator`` never import each other (nor ``mavnav``).
- Nothing imports ``sitl`` except ``sitl`` itself, tests, and the CLI's sitl command.
- ``estimator`` imports no I/O module (serial, socket, spidev, smbus2, pymavlink, ...).
- Only ``drivers/linux.py`` imports spidev, smbus2 or serial.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGES = ("mavnav", "drivers", "estimator", "sitl")
SITL_ALLOWED = ("mavnav/commands/sitl_cmd.py",)
IO_MODULES = ("serial", "socket", "spidev", "smbus2", "pymavlink", "selectors", "asyncio", "subprocess",
              "time", "os", "io", "pathlib", "tomllib")
DEVICE_MODULES = ("spidev", "smbus2", "serial")
FORBIDDEN = {
    "drivers": ("estimator", "mavnav", "sitl"),
    "estimator": ("drivers", "mavnav", "sitl") + IO_MODULES,
    "mavnav": ("sitl",),
}


def imported_modules(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports (absolute imports only)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def violations(root: Path) -> list[str]:
    """Every broken layer rule under ``root``, as ``file: imports X`` lines."""
    found = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            imports = imported_modules(path)
            banned = set(FORBIDDEN.get(package, ()))
            if rel in SITL_ALLOWED:
                banned.discard("sitl")
            if rel != "drivers/linux.py":
                banned.update(DEVICE_MODULES)
            for name in sorted(imports & banned):
                found.append(f"{rel}: imports {name}")
    return found
