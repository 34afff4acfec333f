"""Prepare an isolated OctoPrint basedir: wizards done, users with API keys, virtual printer on.

Used twice:

* ``make serve`` runs it as a script on ``.basedir/`` (an admin whose password is generated once
  and kept in ``.basedir/admin-password.txt``; the virtual printer auto-connects at start-up);
* the pytest harness (``tests/harness/server.py``) imports it to build the test server's basedir.

It writes the files OctoPrint reads (``config.yaml``, ``users.yaml``) directly rather than going
through ``octoprint user add``: every CLI call loads the whole settings machinery (seconds each),
and the CLI cannot set API keys at all.  The formats are those of OctoPrint 1.11's own CI
fixture (``.github/fixtures/with_acl``) and ``octoprint/access/users.py`` (``_version: 2``).
"""

from __future__ import annotations

import argparse
import secrets
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

# Wizard versions of the wizards bundled with OctoPrint 1.11.8 (``get_wizard_version``); a
# version lower than the plugin's, or a missing entry, shows the wizard again.  ``None`` is
# what OctoPrint itself stores for unversioned wizards.
SEEN_WIZARDS: dict[str, Any] = {
    "corewizard": 4,
    "classicwebcam": 1,
    "softwareupdate": 1,
    "file_check": 1,
    "backup": None,
    "tracking": None,
}

# Bundled plugins that only phone home and slow start-up down; nothing here needs them.
DISABLED_PLUGINS = ["announcements", "tracking"]


@dataclass(frozen=True)
class UserSpec:
    """One OctoPrint user to create."""

    name: str
    password: str
    groups: tuple[str, ...] = ("users",)
    apikey: str | None = None
    settings: Mapping[str, Any] = field(default_factory=dict)


def base_config(*, autoconnect: bool = False, secret_key: str | None = None) -> dict[str, Any]:
    """The config.yaml content: first run done, nothing online, virtual printer enabled.

    ``autoconnect`` makes OctoPrint connect to the virtual printer on start-up (``make serve``);
    the test server leaves that to :meth:`OctoPrintServer.connect_printer` so that tests decide.
    """
    config: dict[str, Any] = {
        "server": {
            "firstRun": False,
            "onlineCheck": {"enabled": False},
            "pluginBlacklist": {"enabled": False},
            "seenWizards": dict(SEEN_WIZARDS),
            "secretKey": secret_key or secrets.token_hex(16),
        },
        "plugins": {
            "_disabled": list(DISABLED_PLUGINS),
            "virtual_printer": {"enabled": True},
            "tracking": {"enabled": False},
            "softwareupdate": {"checks": {"octoprint": {"disabled": True}}},
            "pluginmanager": {"repository_ttl": 1_000_000, "notices_ttl": 1_000_000},
        },
    }
    if autoconnect:
        config["serial"] = {
            "autoconnect": True,
            "port": "VIRTUAL",
            "baudrate": 115200,
        }
    return config


def password_hash(password: str) -> str:
    """A hash OctoPrint accepts (it verifies with passlib; pbkdf2_sha256 is always available)."""
    from passlib.hash import pbkdf2_sha256

    return pbkdf2_sha256.hash(password)


def users_yaml(users: Iterable[UserSpec]) -> dict[str, Any]:
    """users.yaml content in the format of OctoPrint 1.11 (file version 2)."""
    data: dict[str, Any] = {"_version": 2}
    for user in users:
        data[user.name] = {
            "password": password_hash(user.password),
            "active": True,
            "groups": list(user.groups),
            "permissions": [],
            "apikey": user.apikey,
            "settings": dict(user.settings),
        }
    return data


def deep_merge(base: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated recursively with ``extra`` (mappings merge, everything else replaces)."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def write_basedir(
    basedir: Path,
    users: Iterable[UserSpec],
    *,
    autoconnect: bool = False,
    extra_config: Mapping[str, Any] | None = None,
) -> None:
    """Write config.yaml and users.yaml into ``basedir`` (created if missing).

    Existing files are merged over (user changes made through the UI survive), but the
    keys this function owns are set again, so a re-run repairs a half-configured basedir.
    """
    basedir.mkdir(parents=True, exist_ok=True)
    config_path = basedir / "config.yaml"
    existing: dict[str, Any] = {}
    if config_path.exists():
        existing = yaml.safe_load(config_path.read_text(encoding="utf-8")) or {}
    secret = (existing.get("server") or {}).get("secretKey")
    config = deep_merge(existing, base_config(autoconnect=autoconnect, secret_key=secret))
    if extra_config:
        config = deep_merge(config, extra_config)
    config_path.write_text(yaml.safe_dump(config, sort_keys=True), encoding="utf-8")
    users_path = basedir / "users.yaml"
    user_data: dict[str, Any] = {}
    if users_path.exists():
        user_data = yaml.safe_load(users_path.read_text(encoding="utf-8")) or {}
    # Users added through the UI stay; the given ones are (re)written.
    user_data.update(users_yaml(users))
    users_path.write_text(yaml.safe_dump(user_data, sort_keys=True), encoding="utf-8")


def _dev_admin_password(basedir: Path) -> str:
    """The ``make serve`` admin password: generated on the first run, then kept."""
    path = basedir / "admin-password.txt"
    if path.exists():
        password = path.read_text(encoding="utf-8").strip()
        if password:
            return password
    basedir.mkdir(parents=True, exist_ok=True)
    password = secrets.token_urlsafe(9)
    path.write_text(password + "\n", encoding="utf-8")
    path.chmod(0o600)
    return password


#: The application name of the key ``make serve`` creates (Settings > Application Keys lists it).
DEV_APP_ID = "make serve (curl)"


def ensure_app_key(basedir: Path, user: str, app_id: str = DEV_APP_ID) -> str:
    """The application key of ``user`` for ``app_id``, created if there is none yet.

    Written where OctoPrint's bundled Application Keys plugin keeps its keys
    (``data/appkeys/keys.yaml``: user -> list of ``{app_id, api_key}``), before OctoPrint
    starts; it then lists the key in Settings > Application Keys like one made there.
    """
    path = basedir / "data" / "appkeys" / "keys.yaml"
    keys: dict[str, Any] = {}
    if path.exists():
        keys = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    for entry in keys.get(user) or []:
        if str(entry.get("app_id", "")).lower() == app_id.lower() and entry.get("api_key"):
            return str(entry["api_key"])
    key = secrets.token_hex(16).upper()
    keys.setdefault(user, []).append({"app_id": app_id, "api_key": key})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(yaml.safe_dump(keys, sort_keys=True), encoding="utf-8")
    tmp.chmod(0o600)
    tmp.replace(path)
    return key


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("basedir", type=Path, help="OctoPrint basedir to prepare")
    parser.add_argument("--user", default="admin", help="admin user name (default: admin)")
    args = parser.parse_args(argv)

    password = _dev_admin_password(args.basedir)
    write_basedir(
        args.basedir,
        [UserSpec(args.user, password, groups=("admins", "users"))],
        autoconnect=True,
    )
    key = ensure_app_key(args.basedir, args.user)
    # This is a developer tool run by make, not plugin code: telling the user is its job.
    print(f"OctoPrint basedir: {args.basedir.resolve()}")
    print(f"Log in as user {args.user!r} with password {password!r}")
    print(f"Application key of {args.user!r} for the REST API (curl -H 'X-Api-Key: …'): {key}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
