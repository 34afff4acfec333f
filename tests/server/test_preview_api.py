"""Preview jobs over the plugin API: started, polled, cached, cancelled."""

from __future__ import annotations

import base64
import os
import time
from pathlib import Path
from typing import Any

from harness import OctoPrintServer
from harness.server_helpers import photograph


def _post(server: OctoPrintServer, body: dict[str, Any]) -> Any:
    return server.api("POST", "/api/plugin/impression", key=server.user_key, json=body)


def _wait_job(server: OctoPrintServer, job: str, timeout: float = 120) -> dict[str, Any]:
    def ended() -> dict[str, Any] | None:
        r = server.api("GET", "/api/plugin/impression", key=server.user_key, params={"job": job})
        assert r.status_code == 200, r.text
        body = r.json()
        assert 0 <= body["progress"] <= 1
        return body if body["status"] != "running" else None

    body = server.wait_for(ended, timeout=timeout, interval=0.3)
    assert body, f"preview {job} did not end\n" + server.log_tail(30)
    return body


def test_preview_is_computed_then_served_from_the_cache(
    octoprint_server: OctoPrintServer, photo_png: Path
) -> None:
    server = octoprint_server
    server.upload(photo_png, name="preview/astronaut photo.png")
    request = {
        "command": "preview",
        "path": "preview/astronaut photo.png",
        "overrides": {"placement.width_mm": 30, "image.k": 4, "toolpath.strategy": "walk"},
    }
    r = _post(server, request)
    assert r.status_code == 202, r.text
    assert r.json()["status"] == "running"
    done = _wait_job(server, r.json()["job"])
    assert done["status"] == "done" and done["error"] is None and done["progress"] == 1
    result = done["result"]
    assert base64.b64decode(result["plan_png"].split(",", 1)[1]).startswith(b"\x89PNG")
    stats = result["stats"]
    assert stats["width_mm"] == 30 and len(stats["mix_order"]) <= 4
    assert stats["estimated_time_s"] > 0 and stats["travel_mm"] > 0
    assert result["toolpath"]["layers"]
    # The predicted print of the same job (the simulator reading its G-code) and its ΔE00.
    predicted = result["predicted"]
    for key in ("top_png", "heatmap_png"):
        assert base64.b64decode(predicted[key].split(",", 1)[1]).startswith(b"\x89PNG")
    assert predicted["delta_e_mean"] > 0 and 0.5 < predicted["coverage"] <= 1
    assert result["source"]["path"] == "preview/astronaut photo.png"
    download = server.api("GET", result["source"]["download_url"], key=server.user_key)
    assert download.status_code == 200 and download.content == photo_png.read_bytes()

    # The same file with the same settings: answered at once from the cache.
    again = _post(server, request)
    assert again.status_code == 200, again.text
    assert again.json()["status"] == "done"
    assert again.json()["result"]["stats"] == stats

    # Other settings: computed anew.
    other = _post(server, dict(request, overrides={**request["overrides"], "image.k": 3}))
    assert other.status_code == 202
    assert len(_wait_job(server, other.json()["job"])["result"]["stats"]["mix_order"]) <= 3


def test_a_replaced_file_is_not_answered_from_the_cache(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = octoprint_server
    first = photograph(tmp_path / "a.png", size=(80, 80), name="astronaut")
    second = photograph(tmp_path / "b.png", size=(80, 80), name="coffee")
    request = {
        "command": "preview",
        "path": "preview/swap.png",
        "overrides": {"placement.width_mm": 20},
    }
    server.upload(first, name="preview/swap.png")
    a = _post(server, request)
    png_a = (
        a.json()["result"]["plan_png"]
        if a.status_code == 200
        else _wait_job(server, a.json()["job"])["result"]["plan_png"]
    )
    server.upload(second, name="preview/swap.png")
    b = _post(server, request)
    assert b.status_code == 202, "a new file under the same name must not hit the cache"
    assert _wait_job(server, b.json()["job"])["result"]["plan_png"] != png_a


def test_cancel_a_running_preview(octoprint_server: OctoPrintServer, tmp_path: Path) -> None:
    server = octoprint_server
    big = photograph(tmp_path / "big.png", size=(900, 900))
    server.upload(big, name="preview/big.png")
    r = _post(
        server,
        {"command": "preview", "path": "preview/big.png", "overrides": {"placement.width_mm": 170}},
    )
    assert r.status_code == 202, r.text
    job = r.json()["job"]
    cancel = _post(server, {"command": "cancel_preview", "job": job})
    assert cancel.status_code == 200, cancel.text
    ended = _wait_job(server, job, timeout=30)
    assert ended["status"] == "cancelled" and ended["result"] is None
    # The worker is usable right after.
    small = _post(
        server,
        {"command": "preview", "path": "preview/big.png", "overrides": {"placement.width_mm": 10}},
    )
    assert _wait_job(server, small.json()["job"])["status"] == "done"


def test_a_corrupt_image_fails_the_preview_readably(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"\xff\xd8\xff\xe0" + b"\x00" * 200)
    octoprint_server.upload(bad, name="preview/bad.jpg")
    r = _post(octoprint_server, {"command": "preview", "path": "preview/bad.jpg"})
    assert r.status_code == 202
    ended = _wait_job(octoprint_server, r.json()["job"])
    assert ended["status"] == "failed" and "bad.jpg" in ended["error"]


def test_a_finished_preview_is_announced_on_the_push_socket(
    octoprint_server: OctoPrintServer, photo_png: Path
) -> None:
    import json
    import time

    import websocket

    server = octoprint_server
    server.upload(photo_png, name="preview/push.png")
    login = server.api("POST", "/api/login", key=server.user_key, json={"passive": True})
    assert login.status_code == 200, login.text
    ws = websocket.create_connection(
        server.base_url.replace("http://", "ws://") + "/sockjs/websocket", timeout=30
    )
    try:
        ws.send(json.dumps({"auth": f"{login.json()['name']}:{login.json()['session']}"}))
        r = _post(
            server,
            {
                "command": "preview",
                "path": "preview/push.png",
                "overrides": {"placement.width_mm": 17},
            },
        )
        assert r.status_code == 202, r.text
        job = r.json()["job"]
        deadline = time.monotonic() + 120
        announced = None
        while time.monotonic() < deadline and announced is None:
            message = json.loads(ws.recv())
            data = message.get("plugin", {})
            if data.get("plugin") == "impression" and data["data"].get("type") == "preview_done":
                if data["data"]["payload"]["job"] == job:
                    announced = data["data"]["payload"]
        assert announced == {"job": job, "status": "done"}
    finally:
        ws.close()


def test_a_newer_preview_of_a_file_replaces_the_waiting_one(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = octoprint_server
    server.upload(photograph(tmp_path / "slider.png", size=(900, 900)), name="preview/slider.png")

    def start(width: float) -> str:
        body = {"command": "preview", "path": "preview/slider.png"}
        r = _post(server, dict(body, overrides={"placement.width_mm": width}))
        assert r.status_code == 202, r.text
        return r.json()["job"]

    def state(job: str) -> dict[str, Any]:
        return server.api(
            "GET", "/api/plugin/impression", key=server.user_key, params={"job": job}
        ).json()

    running = start(170)
    assert server.wait_for(lambda: state(running)["progress"] > 0, timeout=60)
    waiting = start(160)
    newest = start(11)
    # At once: the running preview takes seconds, and one that ended first would be "done".
    _post(server, {"command": "cancel_preview", "job": running})
    assert _wait_job(server, waiting, timeout=30)["status"] == "cancelled"
    assert _wait_job(server, running, timeout=30)["status"] == "cancelled"
    assert _wait_job(server, newest)["status"] == "done"


def test_a_cancelled_preview_leaves_the_kept_picture_to_the_next(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    """The tab's colour count moved twice: the first new preview is cancelled while it
    runs, and the second still starts from the picture the first preview segmented."""
    server = octoprint_server
    server.upload(photograph(tmp_path / "kept.png", size=(900, 900)), name="preview/kept.png")

    def start(k: int) -> str:
        overrides = {"placement.width_mm": 150, "image.k": k}
        r = _post(
            server, {"command": "preview", "path": "preview/kept.png", "overrides": overrides}
        )
        assert r.status_code == 202, r.text
        return r.json()["job"]

    first = _wait_job(server, start(6))
    assert first["status"] == "done" and "superpixels" in first["result"]["times_s"]
    cancelled = start(4)
    running = server.wait_for(
        lambda: (body := server.api(
            "GET", "/api/plugin/impression", key=server.user_key, params={"job": cancelled}
        ).json())["progress"] > 0.3 and body,
        timeout=60, interval=0.1,
    )  # fmt: skip
    assert running and running["status"] == "running", running
    _post(server, {"command": "cancel_preview", "job": cancelled})
    assert _wait_job(server, cancelled)["status"] == "cancelled"
    last = _wait_job(server, start(5))
    assert last["status"] == "done", last
    assert "superpixels" not in last["result"]["times_s"]  # no second SLIC pass


def test_a_preview_compares_both_rendering_intents(
    octoprint_server: OctoPrintServer, photo_png: Path
) -> None:
    server = octoprint_server
    server.upload(photo_png, name="preview/intents.png")
    base = {
        "command": "preview",
        "path": "preview/intents.png",
        "overrides": {"placement.width_mm": 30, "image.k": 4, "image.intent": "colorimetric"},
    }
    # Without the option: the chosen intent's job only.
    plain = _post(server, base)
    assert plain.status_code == 202, plain.text
    alone = _wait_job(server, plain.json()["job"])["result"]
    assert "intents" not in alone and alone["plan_kept"] is False

    # With it: not answered from the plain preview's cache entry, and both plans come back,
    # the chosen intent's first (its picture is the job's plan), each with its figures.
    compared = _post(server, dict(base, compare_intents=True))
    assert compared.status_code == 202, compared.text
    result = _wait_job(server, compared.json()["job"])["result"]
    assert result["plan_kept"] is True  # the plain preview's plan, the other one made now
    chosen, other = result["intents"]
    assert (chosen["intent"], other["intent"]) == ("colorimetric", "perceptual")
    assert chosen["plan_png"] == result["plan_png"]
    assert base64.b64decode(other["plan_png"].split(",", 1)[1]).startswith(b"\x89PNG")
    assert other["plan_png"] != chosen["plan_png"]
    for plan in (chosen, other):
        assert plan["mean_delta_e00"] > 0 and -1 <= plan["lightness_r"] <= 1
        assert 1 <= plan["mixes"] <= 4
    # Colorimetric aims at the least ΔE00, perceptual at the picture's lightness structure.
    assert chosen["mean_delta_e00"] <= other["mean_delta_e00"]
    assert other["lightness_r"] > chosen["lightness_r"]

    # "Use" the other intent: that preview starts from the plans the comparison made...
    flip = dict(
        base, compare_intents=True, overrides={**base["overrides"], "image.intent": "perceptual"}
    )
    flipped = _post(server, flip)
    assert flipped.status_code == 202, flipped.text
    used = _wait_job(server, flipped.json()["job"])["result"]
    assert used["plan_kept"] is True
    assert "superpixels" not in used["times_s"]  # no second SLIC pass
    assert [p["intent"] for p in used["intents"]] == ["perceptual", "colorimetric"]
    assert used["plan_png"] == other["plan_png"]
    assert used["intents"][1]["plan_png"] == chosen["plan_png"]

    # Another toolpath strategy: the same plans (no plan reads the toolpath's settings).
    walk = {**flip["overrides"], "toolpath.strategy": "walk"}
    walked = _post(server, dict(flip, overrides=walk))
    assert walked.status_code == 202, walked.text
    walked = _wait_job(server, walked.json()["job"])["result"]
    assert walked["plan_kept"] is True and walked["plan_png"] == used["plan_png"]
    assert walked["toolpath"] != used["toolpath"]
    # Another number of colours: a plan of its own, from the same segmented picture.
    fewer = _post(server, dict(flip, overrides={**flip["overrides"], "image.k": 3}))
    assert fewer.status_code == 202, fewer.text
    fewer = _wait_job(server, fewer.json()["job"])["result"]
    assert fewer["plan_kept"] is False and "superpixels" not in fewer["times_s"]
    assert len(fewer["stats"]["mix_order"]) <= 3

    # ... and is the very preview that intent makes from the file on its own (the picture
    # touched: a new job, planned afresh from one SLIC pass).
    upload = server.basedir / "uploads" / "preview" / "intents.png"
    os.utime(upload, ns=(time.time_ns(), time.time_ns()))
    fresh = _post(server, flip)
    assert fresh.status_code == 202, fresh.text
    afresh = _wait_job(server, fresh.json()["job"])["result"]
    assert afresh["plan_kept"] is False and "superpixels" in afresh["times_s"]
    for key in ("plan_png", "stats", "intents"):
        assert used[key] == afresh[key], key
    assert used["predicted"]["top_png"] == afresh["predicted"]["top_png"]

    # A wrong type is refused readably.
    bad = _post(server, dict(base, compare_intents="yes"))
    assert bad.status_code == 400 and "compare_intents" in bad.json()["error"]


def test_a_running_preview_carries_its_plan_before_it_is_done(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = octoprint_server
    photo = photograph(tmp_path / "progressive.png", size=(400, 300), name="coffee")
    server.upload(photo, name="preview/progressive.png")
    r = _post(
        server,
        {
            "command": "preview",
            "path": "preview/progressive.png",
            "overrides": {"placement.width_mm": 90},
        },
    )
    assert r.status_code == 202, r.text
    job = r.json()["job"]

    def status(have: str = "") -> dict[str, Any]:
        params = {"job": job, **({"have": have} if have else {})}
        got = server.api("GET", "/api/plugin/impression", key=server.user_key, params=params)
        assert got.status_code == 200, got.text
        return got.json()

    def plan_ready() -> dict[str, Any] | None:
        body = status()
        assert body["status"] == "running", "the preview ended before its plan was seen"
        return body if "plan" in body["ready"] else None

    early = server.wait_for(plan_ready, timeout=120, interval=0.05)
    assert early, server.log_tail(30)
    # The colour plan is there while the predicted print is still being made.
    assert "predicted" not in early["ready"] and early["stage"] != "plan"
    plan = early["parts"]["plan"]
    assert base64.b64decode(plan["plan_png"].split(",", 1)[1]).startswith(b"\x89PNG")
    assert plan["plan"]["width_mm"] == 90 and plan["plan"]["mix_order"]
    # A client that holds the plan is not sent it again.
    later = status(have="plan")
    assert "plan" not in later.get("parts", {})

    done = _wait_job(server, job)
    assert done["status"] == "done"
    assert done["result"]["plan_png"] == plan["plan_png"]
    assert done["result"]["toolpath"]["layers"] and done["result"]["predicted"]["top_png"]
