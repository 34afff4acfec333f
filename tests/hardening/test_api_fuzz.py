"""Random JSON into the settings save and every plugin endpoint, and CSRF.

Whatever arrives, the answer is a clean refusal (4xx with an error text) or a success,
never a 500 or a traceback, and the stored plugin settings stay valid; a refused save
changes nothing.
"""

from __future__ import annotations

from typing import Any

import pytest
import requests
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness import OctoPrintServer
from octoprint_impression import settings as plugin_settings
from octoprint_impression.core.config import Settings, settings_to_dict

FUZZ = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**63)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=40)
    | st.sampled_from(["", "#ff0000", "lab(50,0,0)", "walk", "contour", "kalico", "1e309"])
)
json_values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=4)
    ),
    max_leaves=12,
)


def _leaves(tree: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    for key, value in tree.items():
        if isinstance(value, dict):
            out += _leaves(value, prefix + (key,))
        else:
            out.append(prefix + (key,))
    return out


LEAVES = _leaves(settings_to_dict(Settings()))


@st.composite
def settings_updates(draw: st.DrawFn) -> Any:
    """Mostly real setting paths with random values; sometimes anything at all."""
    if draw(st.integers(0, 4)) == 0:
        return draw(json_values)
    update: dict[str, Any] = {}
    for path in draw(st.lists(st.sampled_from(LEAVES), min_size=1, max_size=4)):
        node = update
        for part in path[:-1]:
            node = node.setdefault(part, {})
        node[path[-1]] = draw(json_values)
    return update


def _stored(server: OctoPrintServer) -> dict[str, Any]:
    r = server.api("GET", "/api/settings")
    assert r.status_code == 200, r.text
    return r.json()["plugins"]["impression"]


def _assert_clean(r: requests.Response) -> None:
    assert r.status_code < 500, (r.status_code, r.request.body, r.text[:500])
    assert "Traceback" not in r.text
    if r.status_code >= 400 and r.headers.get("content-type", "").startswith("application/json"):
        assert r.json().get("error"), r.text


@pytest.fixture
def restore_settings(octoprint_server: OctoPrintServer):
    before = _stored(octoprint_server)
    yield before
    r = octoprint_server.api("POST", "/api/settings", json={"plugins": {"impression": before}})
    assert r.status_code == 200, r.text
    assert _stored(octoprint_server) == before


def _plugin_tree(stored: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in stored.items() if not k.startswith("_")}


@FUZZ
@given(update=settings_updates())
def test_random_settings_saves_are_refused_cleanly_or_stored_valid(
    octoprint_server: OctoPrintServer, restore_settings: dict[str, Any], update: Any
) -> None:
    server = octoprint_server
    before = _stored(server)
    r = server.api("POST", "/api/settings", json={"plugins": {"impression": update}})
    _assert_clean(r)
    after = _stored(server)
    if r.status_code == 400:
        assert "plugins.impression" in r.json()["error"], r.text
        assert after == before, "a refused save changed the stored settings"
    else:
        assert r.status_code == 200, r.text
    # Whatever is stored is valid: the core's settings and the plugin's own group.
    plugin_settings.validate_update(None, _plugin_tree(after))


COMMAND_NAMES = ["colors", "preview", "cancel_preview", "cancel_slice", "slice", "", "__init__"]


@FUZZ
@given(
    command=st.sampled_from(COMMAND_NAMES) | st.text(max_size=20),
    fields=st.dictionaries(
        st.sampled_from(["palette", "path", "overrides", "job", "gcode"]) | st.text(max_size=8),
        json_values,
        max_size=4,
    ),
    caller=st.sampled_from(["user", "admin", "nobody"]),
)
def test_random_plugin_commands_are_refused_cleanly(
    octoprint_server: OctoPrintServer,
    restore_settings: dict[str, Any],
    command: str,
    fields: dict[str, Any],
    caller: str,
) -> None:
    server = octoprint_server
    body = {**fields, "command": command}
    r = server.api("POST", "/api/plugin/impression", key=server.keys[caller], json=body)
    _assert_clean(r)
    if r.status_code == 202:  # a preview really started: cancel it again
        job = r.json()["job"]
        server.api("POST", "/api/plugin/impression", json={"command": "cancel_preview", "job": job})
    assert _stored(server) == restore_settings


@FUZZ
@given(
    params=st.dictionaries(
        st.sampled_from(["job", "slicing", "x"]), st.text(max_size=60), max_size=2
    ),
    raw=st.binary(max_size=200),
)
def test_random_queries_and_bodies_are_refused_cleanly(
    octoprint_server: OctoPrintServer, params: dict[str, str], raw: bytes
) -> None:
    server = octoprint_server
    _assert_clean(server.api("GET", "/api/plugin/impression", key=server.user_key, params=params))
    for content_type in ("application/json", "text/plain"):
        r = server.api(
            "POST",
            "/api/plugin/impression",
            key=server.user_key,
            data=raw,
            headers={"Content-Type": content_type},
        )
        _assert_clean(r)
    r = server.api("POST", "/api/settings", data=raw, headers={"Content-Type": "application/json"})
    _assert_clean(r)


@pytest.mark.parametrize("body", [b"0", b"[]", b"null", b'"preview"', b"[1, 2]", b"{"])
def test_a_command_body_that_is_not_an_object_is_a_400(
    octoprint_server: OctoPrintServer, body: bytes
) -> None:
    """Found by the fuzzing: OctoPrint's command parser answered such bodies with a 500."""
    r = octoprint_server.api(
        "POST",
        "/api/plugin/impression",
        key=octoprint_server.user_key,
        data=body,
        headers={"Content-Type": "application/json"},
    )
    assert r.status_code == 400, r.text
    _assert_clean(r)


# --------------------------------------------------------------------------- CSRF


def _cookie_session(server: OctoPrintServer, user: str) -> tuple[requests.Session, str]:
    """A browser-like session logged in through /api/login; its CSRF token."""
    session = requests.Session()
    session.get(server.base_url + "/", timeout=30)
    token = next(c.value for c in session.cookies if c.name.startswith("csrf_token"))
    r = session.post(
        server.base_url + "/api/login",
        json={"user": user, "pass": server.passwords[user], "remember": False},
        headers={"X-CSRF-Token": token},
        timeout=30,
    )
    assert r.status_code == 200, r.text
    token = next(c.value for c in session.cookies if c.name.startswith("csrf_token"))
    return session, token


CSRF_REQUESTS = {
    "plugin command": (
        "/api/plugin/impression",
        {"command": "colors", "palette": settings_to_dict(Settings())["palette"]},
    ),
    "settings save": ("/api/settings", {"plugins": {"impression": {"image": {"k": 7}}}}),
}


@pytest.mark.parametrize("name", sorted(CSRF_REQUESTS))
def test_a_session_request_without_the_csrf_token_is_refused(
    octoprint_server: OctoPrintServer, restore_settings: dict[str, Any], name: str
) -> None:
    server = octoprint_server
    path, body = CSRF_REQUESTS[name]
    session, token = _cookie_session(server, "admin")
    try:
        refused = session.post(server.base_url + path, json=body, timeout=30)
        assert refused.status_code in (400, 403), (refused.status_code, refused.text[:300])
        assert _stored(server) == restore_settings, "a refused request changed the settings"
        # The same request with the token passes: the refusal was about CSRF alone.
        allowed = session.post(
            server.base_url + path, json=body, headers={"X-CSRF-Token": token}, timeout=30
        )
        assert allowed.status_code == 200, allowed.text[:300]
        wrong = session.post(
            server.base_url + path, json=body, headers={"X-CSRF-Token": "x" + token}, timeout=30
        )
        assert wrong.status_code in (400, 403), wrong.text[:300]
    finally:
        session.close()


# --------------------------------------------------------------------------- slicing overrides

_slice_counter = iter(range(10**6))
_SLICE_ARGUMENTS = {"path", "slicer", "key", "folder", "gcode"}


@pytest.fixture(scope="module")
def fuzz_image(octoprint_server: OctoPrintServer, tmp_path_factory: pytest.TempPathFactory) -> str:
    from harness.server_helpers import photograph

    path = photograph(tmp_path_factory.mktemp("fuzz") / "astro.png", size=(48, 48))
    octoprint_server.upload(path, name="fuzz/astro.png")
    return "fuzz/astro.png"


@settings(
    max_examples=15,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    overrides=st.dictionaries(
        st.sampled_from(["profile." + ".".join(p) for p in LEAVES])
        # (not the names of the harness's own slice() arguments: those are the test's)
        | st.text(max_size=10).filter(lambda k: k not in _SLICE_ARGUMENTS),
        scalars,
        min_size=1,
        max_size=3,
    )
)
def test_random_slicing_overrides_fail_readably_or_slice(
    octoprint_server: OctoPrintServer, fuzz_image: str, overrides: dict[str, Any]
) -> None:
    from harness.server_helpers import slicing_outcome

    server = octoprint_server
    gcode = f"f{next(_slice_counter)}.gcode"
    body = {"profile.placement.width_mm": 15, **overrides}
    r = server.slice(fuzz_image, gcode=gcode, **body)
    _assert_clean(r)
    if r.status_code != 202:
        return
    outcome = slicing_outcome(server, f"fuzz/{gcode}", timeout=120)
    if outcome["status"] == "done":
        text = server.download(f"fuzz/{gcode}").decode()
        codes = [c for c in (line.split(";", 1)[0].strip() for line in text.splitlines()) if c]
        assert codes[-1] == "M84", "the G-code does not end with the end template"
    else:
        assert outcome["status"] == "failed", outcome
        reason = outcome["reason"] or ""
        assert reason and "unexpectedly" not in reason and "internal error" not in reason, reason
        assert server.file_info(f"fuzz/{gcode}") is None
