"""``mavnav signing keygen FILE``: create a MAVLink 2 signing key file (mode 0600).

By default a random passphrase is generated, written as the file's one line and printed once:
type the same passphrase into MAVProxy (``signing setup PASSPHRASE``) or QGroundControl
(Application Settings → MAVLink → signing key); each hashes it with SHA-256, as mavnav does, so
all three hold the same 32-byte key. ``--raw`` writes 32 random bytes instead (for pymavlink
scripts: the key is printed in hex). See :mod:`mavnav.bridge.signing` for the file format.
"""

from __future__ import annotations

import argparse
import secrets
import sys

from mavnav.bridge.signing import SigningError, write_signing_key


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    keygen = sub.add_parser("keygen", help="create a key file (refuses to overwrite one)")
    keygen.add_argument("file", help="key file to create, e.g. config/signing.key")
    what = keygen.add_mutually_exclusive_group()
    what.add_argument("--passphrase", help="use this passphrase instead of a random one")
    what.add_argument("--raw", action="store_true", help="32 random raw bytes instead of a passphrase")


def run(args: argparse.Namespace) -> int:
    try:
        if args.raw:
            key = secrets.token_bytes(32)
            while True:              # a raw key must not read as a line of text (see the file format)
                try:
                    write_signing_key(args.file, key=key)
                    break
                except SigningError as exc:
                    if "not a line of text" not in str(exc):
                        raise
                    key = secrets.token_bytes(32)
            print(f"wrote {args.file} (32 raw bytes, mode 0600); key (hex) {key.hex()}")
        else:
            passphrase = args.passphrase or secrets.token_urlsafe(18)
            key = write_signing_key(args.file, passphrase)
            print(f"wrote {args.file} (passphrase, mode 0600)")
            print(f"passphrase: {passphrase}")
            print(f"  MAVProxy: signing setup {passphrase}")
            print("  QGroundControl: Application Settings > MAVLink > signing key: the same passphrase")
        print(f'set mavlink.signing_key_file = "{args.file}" (relative to the config file\'s folder)')
    except (SigningError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0
