"""Users, roles, passwords, sessions and lockout of the web interface.

* **Roles** (:data:`PERMISSIONS`): operator reads; maintenance may also request the
  self-check, teach and reload the config; QA may export and sign off a shift; admin
  may do all of that and manage users. A visitor who is not logged in (or whose session
  ended) is an operator when ``web.open_view`` is on.
* **Passwords** are stored as Argon2id hashes (argon2-cffi's defaults: RFC 9106's
  low-memory profile), never in clear; a hash made with older parameters is renewed at
  the next login.
* **Lockout**: ``web.lockout_failures`` failed logins in a row lock the account for
  ``web.lockout_min`` minutes; while locked even the right password is refused.
  ``packscan user passwd`` unlocks.
* **Sessions**: a random 256-bit token in an HttpOnly, SameSite=Strict cookie; only its
  SHA-256 is stored. A session ends after ``web.session_idle_min`` without a request
  and ``web.session_max_h`` after its login, at logout, and when its user is disabled.
  Each has its own CSRF token, which every state-changing request must carry.
"""
from __future__ import annotations

import hashlib
import hmac
import re
import secrets
import sqlite3
import time
from dataclasses import dataclass

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

from ..errors import PackscanError
from .settings import ROLES

PERMISSIONS = {
    "operator": frozenset({"view"}),
    "maintenance": frozenset({"view", "verify", "teach", "reload"}),
    "qa": frozenset({"view", "export", "signoff"}),
    "admin": frozenset({"view", "verify", "teach", "reload", "export", "signoff", "users"}),
}
NAME = re.compile(r"^[A-Za-z0-9._-]{1,32}$")
MIN_PASSWORD = 8
_HASHER = PasswordHasher()
# a hash to verify against when the user does not exist, so both cases take as long
_DUMMY_HASH = _HASHER.hash("not a password of anyone")


@dataclass(frozen=True)
class User:
    name: str
    role: str
    disabled: bool = False
    locked_until: float = 0.0
    failures: int = 0

    def can(self, permission: str) -> bool:
        return not self.disabled and permission in PERMISSIONS[self.role]


ANONYMOUS = User("", "operator")


@dataclass(frozen=True)
class Session:
    user: User
    csrf: str
    token_hash: str


@dataclass(frozen=True)
class LoginResult:
    """``session_token`` set on success; ``why`` says what failed (shown to the user
    without telling whether the name exists, except for a lock)."""

    user: str
    session_token: str | None = None
    csrf: str = ""
    why: str = ""
    locked_now: bool = False


def check_name(name: str) -> str:
    if not NAME.match(name or ""):
        raise PackscanError(f"user: {name!r} is not a user name (allowed: 1..32 of A-Z a-z 0-9 . _ -)")
    return name


def check_role(role: str) -> str:
    if role not in ROLES:
        raise PackscanError(f"user: role {role!r} is not allowed (allowed: {', '.join(ROLES)})")
    return role


def check_password(password: str) -> str:
    if len(password or "") < MIN_PASSWORD:
        raise PackscanError(f"user: the password is too short (allowed: at least {MIN_PASSWORD} characters)")
    return password


def _token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


class Accounts:
    """The users and sessions in the web database (``conn``: :func:`~.db.connect`)."""

    def __init__(self, conn: sqlite3.Connection, *, idle_s: float = 1800.0, max_s: float = 43200.0,
                 lockout_failures: int = 5, lockout_s: float = 900.0, clock=time.time):
        self.conn = conn
        self.idle_s, self.max_s = idle_s, max_s
        self.lockout_failures, self.lockout_s = lockout_failures, lockout_s
        self.clock = clock

    @classmethod
    def from_settings(cls, conn, settings, clock=time.time) -> "Accounts":
        return cls(conn, idle_s=settings.session_idle_min * 60.0, max_s=settings.session_max_h * 3600.0,
                   lockout_failures=settings.lockout_failures, lockout_s=settings.lockout_min * 60.0,
                   clock=clock)

    # ------------------------------------------------------------------ users
    def get(self, name: str) -> User | None:
        row = self.conn.execute("SELECT name, role, disabled, locked_until, failures FROM users "
                                "WHERE name = ?", (name,)).fetchone()
        return None if row is None else User(row[0], row[1], bool(row[2]), row[3], row[4])

    def list(self) -> list[User]:
        rows = self.conn.execute("SELECT name, role, disabled, locked_until, failures FROM users "
                                 "ORDER BY name").fetchall()
        return [User(r[0], r[1], bool(r[2]), r[3], r[4]) for r in rows]

    def add(self, name: str, role: str, password: str) -> User:
        check_name(name), check_role(role), check_password(password)
        now = self.clock()
        try:
            self.conn.execute("INSERT INTO users (name, role, hash, created, changed) VALUES "
                              "(?, ?, ?, ?, ?)", (name, role, _HASHER.hash(password), now, now))
        except sqlite3.IntegrityError:
            raise PackscanError(f"user: {name!r} exists already (packscan user passwd changes "
                                f"the password)") from None
        return self.get(name)

    def set_password(self, name: str, password: str) -> None:
        """New password; also unlocks the account and ends its sessions."""
        check_password(password)
        self._require(name)
        self.conn.execute("BEGIN IMMEDIATE")
        self.conn.execute("UPDATE users SET hash = ?, failures = 0, locked_until = 0, changed = ? "
                          "WHERE name = ?", (_HASHER.hash(password), self.clock(), name))
        self.conn.execute("DELETE FROM sessions WHERE user = ?", (name,))
        self.conn.execute("COMMIT")

    def set_disabled(self, name: str, disabled: bool = True) -> None:
        self._require(name)
        self.conn.execute("BEGIN IMMEDIATE")
        self.conn.execute("UPDATE users SET disabled = ?, changed = ? WHERE name = ?",
                          (int(disabled), self.clock(), name))
        if disabled:
            self.conn.execute("DELETE FROM sessions WHERE user = ?", (name,))
        self.conn.execute("COMMIT")

    def set_role(self, name: str, role: str) -> None:
        check_role(role)
        self._require(name)
        self.conn.execute("UPDATE users SET role = ?, changed = ? WHERE name = ?",
                          (role, self.clock(), name))

    def _require(self, name: str) -> User:
        user = self.get(name)
        if user is None:
            raise PackscanError(f"user: {name!r}: no such user (packscan user add creates one)")
        return user

    # ------------------------------------------------------------------ login
    def login(self, name: str, password: str) -> LoginResult:
        """Check a password; on success a new session. Counts failures and locks."""
        now = self.clock()
        row = self.conn.execute("SELECT hash, disabled, locked_until, failures FROM users "
                                "WHERE name = ?", (name,)).fetchone()
        if row is None:
            _verify(_DUMMY_HASH, password)
            return LoginResult(name, why="wrong user name or password")
        stored, disabled, locked_until, failures = row
        if locked_until > now:
            return LoginResult(name, why=f"account locked after {self.lockout_failures} failed "
                               f"logins; try again in {max(1, round((locked_until - now) / 60))} min "
                               f"or ask an admin")
        if not _verify(stored, password):
            failures += 1
            lock = failures >= self.lockout_failures
            self.conn.execute("UPDATE users SET failures = ?, locked_until = ? WHERE name = ?",
                              (0 if lock else failures, now + self.lockout_s if lock else 0.0, name))
            return LoginResult(name, why="account locked after too many failed logins" if lock
                               else "wrong user name or password", locked_now=lock)
        if disabled:
            return LoginResult(name, why="account disabled")
        if _HASHER.check_needs_rehash(stored):
            self.conn.execute("UPDATE users SET hash = ? WHERE name = ?", (_HASHER.hash(password), name))
        token, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
        self.conn.execute("BEGIN IMMEDIATE")
        self.conn.execute("UPDATE users SET failures = 0, locked_until = 0 WHERE name = ?", (name,))
        self.conn.execute("DELETE FROM sessions WHERE created < ? OR seen < ?",
                          (now - self.max_s, now - self.idle_s))
        self.conn.execute("INSERT INTO sessions VALUES (?, ?, ?, ?, ?)",
                          (_token_hash(token), name, csrf, now, now))
        self.conn.execute("COMMIT")
        return LoginResult(name, session_token=token, csrf=csrf)

    def session(self, token: str | None) -> Session | None:
        """The live session of a cookie's token (its idle time renewed), else None."""
        if not token:
            return None
        key = _token_hash(token)
        row = self.conn.execute("SELECT user, csrf, created, seen FROM sessions WHERE token_hash = ?",
                                (key,)).fetchone()
        if row is None:
            return None
        now = self.clock()
        user = self.get(row[0])
        if user is None or user.disabled or now - row[2] > self.max_s or now - row[3] > self.idle_s:
            self.conn.execute("DELETE FROM sessions WHERE token_hash = ?", (key,))
            return None
        self.conn.execute("UPDATE sessions SET seen = ? WHERE token_hash = ?", (now, key))
        return Session(user, row[1], key)

    def logout(self, session: Session) -> None:
        self.conn.execute("DELETE FROM sessions WHERE token_hash = ?", (session.token_hash,))


def _verify(stored: str, password: str) -> bool:
    try:
        return _HASHER.verify(stored, password)
    except (VerificationError, InvalidHashError):
        return False


def csrf_ok(expected: str, given: str | None) -> bool:
    """Constant-time comparison of a request's CSRF token with the session's."""
    return bool(expected) and bool(given) and hmac.compare_digest(expected, given)
