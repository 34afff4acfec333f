"""Plugin settings: defaults, validation on save, migration of older layouts.

``settings.plugins.impression`` is the nested tree of
:func:`~octoprint_impression.core.config.settings_to_dict` (``Settings()``),
plus the plugin's own group ``worker`` (:data:`PLUGIN_DEFAULTS`: how the
plugin runs its jobs, nothing a G-code depends on, so not part of the core's
settings, the slicing profiles or the CLI).
Every write is checked by :func:`~octoprint_impression.core.config.settings_from_dict`
before anything is stored: OctoPrint's ``POST /api/settings`` swallows
exceptions raised by ``on_settings_save`` (it logs them and answers 200), so
the refusal happens in an ``octoprint.server.api.before_request`` handler
(:func:`refuse_invalid_settings`), which answers 400 with the offending field
named and leaves the stored settings as they were.
"""

from __future__ import annotations

import copy
import logging
import re
from typing import Any

from .core.config import Settings, settings_from_dict, settings_to_dict
from .core.errors import ConfigError
from .worker import DEFAULT_RELEASE_AFTER_S

__all__ = [
    "PLUGIN_DEFAULTS",
    "RESTRICTED_PATHS",
    "VERSION",
    "defaults",
    "effective_tree",
    "plugin_values",
    "migrate",
    "refuse_invalid_settings",
    "repair",
    "validate_update",
]

#: Settings layout version (``_config_version`` in config.yaml).
#:
#: - ``None``: stored before versioning (development builds): may hold keys
#:   the core no longer knows or values it refuses; :func:`repair` fixes them.
#: - ``1``: the :class:`~octoprint_impression.core.config.Settings` tree.
#: - ``2``: palette mode ``auto`` and the perceptual intent became the defaults.
#:   A user who never chose a mode gets them; one who keeps their
#:   own mix list (and chose no mode) keeps what they printed with: mode
#:   ``nearest``, intent ``colorimetric`` (:func:`_keep_own_mixes`).
VERSION = 2

CONFIG_VERSION_KEY = "_config_version"

#: Start and end G-code are only shown to users who may change them.
RESTRICTED_PATHS = [
    ["machine", ("start_gcode", "")],
    ["machine", ("end_gcode", "")],
]

#: The plugin's own settings (not the pipeline's), with their ranges.
#:
#: ``worker.release_after_s``: seconds the warm worker process (previews, the
#: settings swatches, calibration) waits for its next job before it exits and
#: hands its memory back; 0 ends it after every job.
PLUGIN_DEFAULTS: dict[str, dict[str, Any]] = {
    "worker": {"release_after_s": int(DEFAULT_RELEASE_AFTER_S)}
}
_PLUGIN_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "worker": {"release_after_s": (0, 86_400)}
}

_logger = logging.getLogger("octoprint.plugins.impression.settings")


def defaults() -> dict[str, Any]:
    """The default settings tree (the core's settings and the plugin's own group)."""
    return {**settings_to_dict(Settings()), **copy.deepcopy(PLUGIN_DEFAULTS)}


def _plugin_part(tree: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in tree.items() if k in PLUGIN_DEFAULTS}


def _check_plugin_part(part: dict[str, Any]) -> None:
    """Refuse what the plugin's own group cannot hold (ConfigError naming the field)."""
    for group, values in part.items():
        if not isinstance(values, dict):
            raise ConfigError(group, "must be a mapping")
        for name, value in values.items():
            where = f"{group}.{name}"
            if name not in _PLUGIN_RANGES[group]:
                raise ConfigError(where, "unknown setting")
            lo, hi = _PLUGIN_RANGES[group][name]
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not ok or value != value:
                raise ConfigError(where, f"must be a number, got {value!r}")
            if not lo <= value <= hi:
                raise ConfigError(where, f"must be within {lo:g}..{hi:g}, got {value:g}")


def plugin_values(stored: dict[str, Any] | None) -> dict[str, Any]:
    """The plugin's own group as in effect: the stored values over :data:`PLUGIN_DEFAULTS`.

    A stored value the plugin cannot use falls back to its default.
    """
    out = copy.deepcopy(PLUGIN_DEFAULTS)
    for group, values in _plugin_part(stored or {}).items():
        for name, value in (values if isinstance(values, dict) else {}).items():
            try:
                _check_plugin_part({group: {name: value}})
            except ConfigError:
                continue
            out[group][name] = value
    return out


def _merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """Deep-merge like OctoPrint's ``dict_merge``: mappings merge, anything else replaces."""
    out = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _strip_version(tree: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in tree.items() if k != CONFIG_VERSION_KEY}


def _core_part(tree: dict[str, Any]) -> dict[str, Any]:
    """The tree without the version key and the plugin's own group: the core's settings."""
    return {k: v for k, v in _strip_version(tree).items() if k not in PLUGIN_DEFAULTS}


def effective_tree(stored: dict[str, Any] | None) -> dict[str, Any]:
    """The core's settings: its defaults overlaid with the stored (partial) tree.

    Neither the version key nor the plugin's own group (:func:`plugin_values`) is in it.
    """
    return _merge(settings_to_dict(Settings()), _core_part(stored or {}))


def validate_update(stored: dict[str, Any] | None, update: Any) -> Settings:
    """Validate the settings an update would produce.

    Parameters
    ----------
    stored
        What is stored now (partial; merged over the defaults).
    update
        The incoming (partial) tree, as posted to ``/api/settings``.

    Raises
    ------
    ConfigError
        Naming the first offending field.
    """
    if not isinstance(update, dict):
        raise ConfigError("", "must be a mapping")  # the caller names plugins.impression
    _check_plugin_part(_plugin_part(update))
    return settings_from_dict(_merge(effective_tree(stored), _core_part(update)))


# --------------------------------------------------------------------------- migration

_INDEX_RE = re.compile(r"^(.*)\[(\d+)\]$")


def _delete(tree: dict[str, Any], field: str) -> bool:
    """Remove the stored value at a dotted field path, so its default applies.

    ``palette.mixes[2].ratios`` removes mix 2 (one bad mix should not cost the
    user the whole palette); a field of the palette as a whole resets the palette.
    """
    parts = field.split(".")
    # Anything wrong with a mix list entry drops that entry.
    for i, part in enumerate(parts):
        m = _INDEX_RE.match(part)
        if m:
            node: Any = tree
            for p in parts[:i]:
                node = node.get(p) if isinstance(node, dict) else None
            lst = node.get(m.group(1)) if isinstance(node, dict) else None
            idx = int(m.group(2))
            if isinstance(lst, list) and idx < len(lst):
                if len(lst) > 1:
                    del lst[idx]
                else:
                    del node[m.group(1)]
                return True
            return False
    if parts[0] == "palette" and len(parts) <= 2:
        return tree.pop("palette", None) is not None
    if field == "placement":
        # "give width_mm or height_mm, not both": keep the width.
        placement = tree.get("placement")
        return isinstance(placement, dict) and placement.pop("height_mm", None) is not None
    node = tree
    for p in parts[:-1]:
        node = node.get(p)
        if not isinstance(node, dict):
            return False
    return node.pop(parts[-1], None) is not None


def repair(stored: dict[str, Any] | None) -> tuple[dict[str, Any], list[str]]:
    """Make a stored tree valid by dropping what the core refuses.

    Each refused field falls back to its default (a refused mix is removed);
    this repeats until the tree validates.

    Returns
    -------
    tree, problems
        The repaired partial tree (version key removed) and one line per
        field that was dropped, for the log.
    """
    stored = stored or {}
    problems: list[str] = []
    # The plugin's own group: each value it cannot use falls back to its default.
    own: dict[str, dict[str, Any]] = {}
    for group, values in _plugin_part(stored).items():
        if not isinstance(values, dict):
            problems.append(f"{group}: must be a mapping (the defaults apply)")
            continue
        for name, value in values.items():
            try:
                _check_plugin_part({group: {name: value}})
            except ConfigError as exc:
                problems.append(f"{exc} (the default applies)")
                continue
            own.setdefault(group, {})[name] = value
    tree = copy.deepcopy(_core_part(stored))
    for _ in range(200):
        try:
            settings_from_dict(effective_tree(tree))
            return {**tree, **own}, problems
        except ConfigError as exc:
            problems.append(str(exc))
            if not _delete(tree, exc.field):
                # Cross-field trouble we cannot pin on one stored value.
                break
    problems.append("settings reset to defaults")
    return dict(own), problems


def _keep_own_mixes(tree: dict[str, Any]) -> list[str]:
    """Layout 1 → 2: a stored mix list of one's own keeps mode ``nearest`` (see :data:`VERSION`).

    Before layout 2 the default mode was ``nearest`` (cluster centres onto the
    palette's mixes); an own list (measured colours, chosen ratios) was what the
    user meant to print with, so it stays the only choice.
    """
    palette = tree.get("palette")
    mixes = palette.get("mixes") if isinstance(palette, dict) else None
    if not isinstance(mixes, list) or mixes == defaults()["palette"]["mixes"]:
        return []
    image = tree.setdefault("image", {})
    if not isinstance(image, dict) or "palette_mode" in image:
        return []
    image["palette_mode"] = "nearest"
    image.setdefault("intent", "colorimetric")
    return [
        "the new default palette mode for the own mix list (image.palette_mode stays 'nearest')"
    ]


def migrate(stored: dict[str, Any] | None, current: int | None) -> tuple[dict[str, Any], list[str]]:
    """Bring a stored tree from layout ``current`` to :data:`VERSION`."""
    problems: list[str] = []
    tree = copy.deepcopy(_strip_version(stored or {}))
    if current is None:
        tree, problems = repair(tree)
    if current is None or current < 2:
        problems += _keep_own_mixes(tree)
    return tree, problems


# --------------------------------------------------------------------------- save guard


def refuse_invalid_settings(get_stored: Any) -> Any:
    """A ``before_request`` handler refusing invalid plugin settings with HTTP 400.

    Parameters
    ----------
    get_stored
        Callable returning the plugin's stored (partial) settings tree.
    """

    def handler() -> Any:
        from flask import request
        from octoprint.access.permissions import Permissions

        if request.method != "POST" or request.endpoint != "api.setSettings":
            return None
        # Without SETTINGS the route answers 403 itself; do not leak validation.
        if not Permissions.SETTINGS.can():
            return None
        data = request.get_json(silent=True)
        if not isinstance(data, dict):
            return None
        plugins = data.get("plugins")
        if not isinstance(plugins, dict) or "impression" not in plugins:
            return None
        try:
            validate_update(get_stored(), plugins["impression"])
        except ConfigError as exc:
            _logger.info("Refused invalid Impression settings: %s", exc)
            from flask_babel import gettext

            from .api_errors import api_error

            api_error(
                400,
                gettext(
                    "Settings not saved: %(error)s",
                    error="plugins.impression" + (f".{exc}" if exc.field else f": {exc.message}"),
                ),
            )
        return None

    return handler
