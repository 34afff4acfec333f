"""The German catalog: complete, well-formed, compiled into the package, served by OctoPrint.

Sources are ``translations/messages.pot`` and ``translations/de/LC_MESSAGES/messages.po``;
``make babel-compile`` writes ``octoprint_impression/translations/de/LC_MESSAGES/messages.{mo,po}``.
When a test here fails after UI strings changed: ``make babel-update``, translate the new
entries in ``translations/de/LC_MESSAGES/messages.po``, then ``make babel-compile``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from babel.messages.catalog import Catalog
from babel.messages.mofile import read_mo
from babel.messages.pofile import read_po
from babel.support import Translations

from harness import REPO_ROOT, OctoPrintServer

SOURCE_PO = REPO_ROOT / "translations" / "de" / "LC_MESSAGES" / "messages.po"
SHIPPED_DIR = REPO_ROOT / "octoprint_impression" / "translations"
SHIPPED_MO = SHIPPED_DIR / "de" / "LC_MESSAGES" / "messages.mo"
SHIPPED_PO = SHIPPED_DIR / "de" / "LC_MESSAGES" / "messages.po"
HINT = "run `make babel-update`, translate translations/de/..., then `make babel-compile`"


def _pybabel() -> str:
    return str(Path(sys.executable).parent / "pybabel")


def _read_po(path: Path) -> Catalog:
    with open(path, "rb") as f:
        return read_po(f, locale="de")


def _plain(value: object) -> object:
    """A plural entry's forms as a tuple (read_mo gives lists, read_po tuples)."""
    return tuple(value) if isinstance(value, (list, tuple)) else value


def _translations(catalog: Catalog) -> dict[object, object]:
    """msgid -> msgstr of the entries that are translated and not fuzzy."""
    return {
        _plain(m.id): _plain(m.string)
        for m in catalog
        if m.id and m.string and all(_plain(m.string)) and not m.fuzzy
    }


@pytest.fixture(scope="module")
def source() -> Catalog:
    return _read_po(SOURCE_PO)


@pytest.fixture(scope="module")
def extracted(tmp_path_factory: pytest.TempPathFactory) -> Catalog:
    """The strings the sources use now, extracted as ``make babel-extract`` does."""
    pot = tmp_path_factory.mktemp("babel") / "messages.pot"
    subprocess.run(
        [_pybabel(), "extract", "-F", "babel.cfg", "-k", "lazy_gettext"]
        + ["-o", str(pot), "octoprint_impression"],
        cwd=REPO_ROOT,
        check=True,
        capture_output=True,
    )
    with open(pot, "rb") as f:
        return read_po(f)


def test_german_catalog_compiles_with_pybabel(tmp_path: Path) -> None:
    out = tmp_path / "messages.mo"
    result = subprocess.run(
        [_pybabel(), "compile", "-l", "de", "-i", str(SOURCE_PO), "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert out.stat().st_size > 0


def test_placeholders_survive_translation(source: Catalog) -> None:
    # A translation that drops or renames %(name)s would raise in the UI at run time.
    problems = [f"{m.id!r}: {e}" for m, errors in source.check() for e in errors]
    assert problems == []


def test_every_source_string_is_translated(source: Catalog, extracted: Catalog) -> None:
    wanted = {m.id for m in extracted if m.id}
    assert wanted, "no translatable strings found: is babel.cfg still right?"
    missing = sorted(str(i) for i in wanted - set(_translations(source)))
    assert missing == [], f"{len(missing)} strings lack a German translation ({HINT})"


def test_no_fuzzy_entries_are_left(source: Catalog) -> None:
    fuzzy = sorted(str(m.id) for m in source if m.id and m.fuzzy)
    assert fuzzy == [], f"check and un-fuzzy these ({HINT})"


def test_package_catalog_is_compiled_from_the_current_source(source: Catalog) -> None:
    with open(SHIPPED_MO, "rb") as f:
        shipped = read_mo(f)
    shipped_messages = {_plain(m.id): _plain(m.string) for m in shipped if m.id}
    assert shipped_messages == _translations(source), f"stale {SHIPPED_MO} ({HINT})"


def test_browser_catalog_matches_the_compiled_one() -> None:
    # OctoPrint feeds the browser from the .po beside the .mo; both must say the same.
    with open(SHIPPED_MO, "rb") as f:
        mo_messages = {_plain(m.id): _plain(m.string) for m in read_mo(f) if m.id}
    assert _translations(_read_po(SHIPPED_PO)) == mo_messages
    assert not any(m.fuzzy for m in _read_po(SHIPPED_PO) if m.id)


def test_package_catalog_loads_and_translates(source: Catalog) -> None:
    translations = Translations.load(str(SHIPPED_DIR), locales=["de"], domain="messages")
    assert isinstance(translations, Translations), "no German catalog in the package"
    german = {k: v for k, v in _translations(source).items() if isinstance(k, str) and k != v}
    assert german, "the German catalog translates nothing"
    for msgid, msgstr in german.items():
        assert translations.gettext(msgid) == msgstr


def test_octoprint_serves_the_plugin_strings_to_a_german_browser(
    octoprint_server: OctoPrintServer, source: Catalog
) -> None:
    response = octoprint_server.api("GET", "/i18n/de/messages.js")
    assert response.status_code == 200
    # `window.BABEL_TO_LOAD_de = {"messages": {...}, ...};`: the catalog the browser's gettext uses.
    payload = response.text.split("=", 1)[1].strip().rstrip(";")
    served = json.loads(payload)["messages"]
    # OctoPrint merges the plugin catalogs first and its own last, so for a msgid the core
    # also has ("Printing") the browser shows the core's German; check the plugin's own.
    import octoprint

    core_po = (
        Path(octoprint.__file__).parent / "translations" / "de" / "LC_MESSAGES" / "messages.po"
    )
    core_ids = set(_translations(_read_po(core_po)))
    own = {
        k: v for k, v in _translations(source).items() if isinstance(k, str) and k not in core_ids
    }
    assert own
    assert {k: served.get(k) for k in own} == own
