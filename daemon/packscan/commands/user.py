"""``packscan user add|passwd|disable|enable|list NAME --config FILE``: the web interface's users.

Users live in ``web.sqlite3`` in the config's ``storage.data_dir``; the web process need
not be stopped. Passwords are asked twice at the terminal, or read as one line from
stdin with ``--password-stdin`` (scripts); only their Argon2 hashes are stored. ``passwd``
also unlocks a locked account. Every change goes to the audit trail as done by
``cli:<login name>``.
"""
from __future__ import annotations

import getpass
import os
import sys

from ..config.appliance import load_appliance
from ..errors import PackscanError
from ..web.audit import AuditTrail
from ..web.db import connect
from ..web.settings import ROLES, WebSettings
from ..web.users import Accounts, check_password


def _password(args) -> str:
    if args.password_stdin:
        return sys.stdin.readline().rstrip("\r\n")
    if not sys.stdin.isatty():
        raise PackscanError("user: no terminal to ask the password at (use --password-stdin)")
    first = getpass.getpass(f"password for {args.name}: ")
    check_password(first)
    if getpass.getpass("again: ") != first:
        raise PackscanError("user: the two passwords differ")
    return first


def _who() -> str:
    try:
        return f"cli:{os.getlogin()}"
    except OSError:
        return f"cli:uid {os.getuid()}"


def handler(args) -> int:
    settings = WebSettings.from_config(load_appliance(args.config))
    conn = connect(settings.db_path, create=args.action == "add")
    try:
        accounts, audit = Accounts.from_settings(conn, settings), AuditTrail(conn)
        if args.action == "list":
            for user in accounts.list():
                state = "disabled" if user.disabled else ("locked" if user.locked_until else "active")
                print(f"{user.name}\t{user.role}\t{state}")
            return 0
        if args.action == "add":
            if not args.role:
                raise PackscanError(f"user add: --role is required (allowed: {', '.join(ROLES)})")
            accounts.add(args.name, args.role, _password(args))
            audit.record(_who(), "user_add", {"user": args.name, "role": args.role})
        elif args.action == "passwd":
            accounts.set_password(args.name, _password(args))
            audit.record(_who(), "user_passwd", {"user": args.name})
        else:
            accounts.set_disabled(args.name, args.action == "disable")
            audit.record(_who(), f"user_{args.action}", {"user": args.name})
        print(f"user {args.name}: {args.action} done ({settings.db_path})")
        return 0
    finally:
        conn.close()


def register(subparsers) -> None:
    p = subparsers.add_parser("user", help="add, change or disable a web interface user",
                              description=__doc__.splitlines()[0])
    p.add_argument("action", choices=("add", "passwd", "disable", "enable", "list"))
    p.add_argument("name", nargs="?", default="", help="user name (1..32 of A-Z a-z 0-9 . _ -)")
    p.add_argument("--config", required=True, help="appliance or sim config (TOML)")
    p.add_argument("--role", choices=ROLES, help="add: operator (reads), maintenance (self-check, "
                   "teach, reload), qa (export, sign-off) or admin (all, and users)")
    p.add_argument("--password-stdin", action="store_true", help="read the password from stdin")
    p.set_defaults(func=handler)
