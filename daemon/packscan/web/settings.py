"""The ``[web]`` table of the appliance config: :data:`WEB_SCHEMA` and :class:`WebSettings`.

Composed into the appliance schema as the ``web`` section (like the PLC's), so a bad key
refuses a start with ``FILE: web.key: what (allowed: ...)``. :meth:`WebSettings.from_config`
checks what the schema cannot (shift times, a certificate without its key).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..config.schema import ConfigError, Key, Section

ROLES = ("operator", "maintenance", "qa", "admin")
_SHIFT = re.compile(r"^([01]\d|2[0-3]):([0-5]\d)$")

WEB_SCHEMA = Section(doc="the station's web interface (its own process, read-only on the "
                     "results; users with `packscan user add`)", optional=True, keys={
    "enabled": Key("bool", False, "serve the web interface (create an admin user first: "
                   "packscan user add NAME --role admin --config FILE)"),
    "host": Key("str", "127.0.0.1", "address to listen on: 127.0.0.1 this machine only, "
                "0.0.0.0 every IPv4 interface, or one interface's address"),
    "port": Key("int", 8080, "TCP port (0 picks a free one; ports below 1024 need "
                "CAP_NET_BIND_SERVICE)", lo=0, hi=65535),
    "tls_cert": Key("str", "", "PEM certificate for HTTPS (with tls_key); empty: plain "
                    "HTTP; relative to this file"),
    "tls_key": Key("str", "", "PEM private key of tls_cert; relative to this file"),
    "open_view": Key("bool", True, "pages may be viewed without logging in, as an operator "
                     "(read only); false: every page needs a login"),
    "session_idle_min": Key("int", 30, "a session ends after this long without a request, "
                            "minutes", lo=1, hi=1440),
    "session_max_h": Key("int", 12, "a session ends this long after its login, hours",
                         lo=1, hi=168),
    "lockout_failures": Key("int", 5, "failed logins in a row that lock an account",
                            lo=1, hi=100),
    "lockout_min": Key("int", 15, "how long a locked account stays locked, minutes "
                       "(packscan user passwd unlocks at once)", lo=1, hi=10080),
    "shifts": Key("list[str]", ["06:00", "14:00", "22:00"], "local start times of the "
                  "shifts, HH:MM, each shift runs to the next start", length=(1, 12)),
    "page_size": Key("int", 50, "results per page of the history", lo=10, hi=500),
    "queue": Key("int", 64, "messages the daemon may hold for the web process before it "
                 "drops them (the cycle never waits for the web)", lo=8, hi=4096),
})

#: ``web`` keys that are paths, resolved against the config file's folder
PATH_KEYS = ("tls_cert", "tls_key")


@dataclass(frozen=True)
class WebSettings:
    """The validated ``[web]`` table, with the data folder the interface reads."""

    data_dir: Path
    enabled: bool = False
    host: str = "127.0.0.1"
    port: int = 8080
    tls_cert: str = ""
    tls_key: str = ""
    open_view: bool = True
    session_idle_min: int = 30
    session_max_h: int = 12
    lockout_failures: int = 5
    lockout_min: int = 15
    shifts: tuple[str, ...] = ("06:00", "14:00", "22:00")
    page_size: int = 50
    queue: int = 64

    @property
    def db_path(self) -> Path:
        """Users, sessions, the audit trail, the fault log and sign-offs."""
        return self.data_dir / "web.sqlite3"

    @property
    def scheme(self) -> str:
        return "https" if self.tls_cert else "http"

    def shift_minutes(self) -> list[int]:
        """Shift starts as minutes after local midnight, ascending."""
        return sorted(int(s[:2]) * 60 + int(s[3:]) for s in self.shifts)

    @classmethod
    def from_config(cls, cfg: dict) -> "WebSettings":
        """From a loaded appliance config; :class:`ConfigError` naming ``web.<key>``."""
        table, file = cfg["web"], cfg.get("_file", "config")
        errors = [f"{file}: web.shifts[{i}]: {s!r} is not a time of day (allowed: HH:MM, "
                  f"00:00..23:59)" for i, s in enumerate(table["shifts"]) if not _SHIFT.match(s)]
        if len(set(table["shifts"])) != len(table["shifts"]):
            errors.append(f"{file}: web.shifts: {table['shifts']} names a time twice (allowed: "
                          f"distinct start times)")
        if bool(table["tls_cert"]) != bool(table["tls_key"]):
            errors.append(f"{file}: web.{'tls_key' if table['tls_cert'] else 'tls_cert'}: "
                          f"missing (required with web.{'tls_cert' if table['tls_cert'] else 'tls_key'})")
        if errors:
            raise ConfigError(errors)
        values = {k: table[k] for k in WEB_SCHEMA.keys}
        values["shifts"] = tuple(values["shifts"])
        return cls(data_dir=Path(cfg["storage"]["data_dir"]), **values)
