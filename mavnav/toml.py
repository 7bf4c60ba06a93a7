"""The TOML reader: :mod:`tomllib` on Python ≥ 3.11, its backport ``tomli`` (same API) on 3.10."""

from __future__ import annotations

import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised by the Python 3.10 run of the unit tests
    import tomli as tomllib

__all__ = ["tomllib"]
