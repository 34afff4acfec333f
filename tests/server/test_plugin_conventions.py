"""In a real OctoPrint: the Software Update plugin knows the plugin, its templates are
autoescaped (no warning at start), and the plugin reports its licence and home page."""

from __future__ import annotations

import importlib.metadata

import octoprint_impression as plugin_module
from harness import OctoPrintServer


def test_software_update_checks_the_plugins_releases(octoprint_server: OctoPrintServer) -> None:
    r = octoprint_server.api(
        "GET", "/plugin/softwareupdate/check", params={"check": "impression"}, timeout=60
    )
    assert r.status_code == 200, r.text
    info = r.json()["information"]["impression"]
    assert info["displayName"] == "Impression"
    assert info["displayVersion"] == importlib.metadata.version("OctoPrint-Impression")
    # The test machine is offline: a github_release check that tried the network says so
    # (a check OctoPrint does not know would be an "unknown" error instead).
    assert info["error"] == "network", info
    assert not info["updateAvailable"]


def test_templates_are_autoescaped_so_octoprint_does_not_warn(
    octoprint_server: OctoPrintServer,
) -> None:
    log = octoprint_server.log_path.read_text(encoding="utf-8", errors="replace")
    assert "Impression (" in log  # the plugin was loaded and listed
    warnings = [
        line
        for line in log.splitlines()
        if "octoprint.plugins.impression" in line and "not being autoescaped" in line
    ]
    assert warnings == []


def test_plugin_manager_shows_licence_and_home_page(octoprint_server: OctoPrintServer) -> None:
    r = octoprint_server.api("GET", "/plugin/pluginmanager/plugins")
    assert r.status_code == 200, r.text
    entry = {p["key"]: p for p in r.json()["plugins"]}["impression"]
    assert entry["license"] == plugin_module.__plugin_license__
    assert entry["url"] == plugin_module.__plugin_url__
