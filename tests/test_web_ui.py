"""The page as a first visitor uses it, in headless Chromium (measured by web/test/drive.mjs, its UI parts in
drive_ui.mjs and drive_bad.mjs): the default push that every variable-stiffness export survives, keys that
act on the robot whatever has the focus, the push form refusing bad values, the layout at phone, laptop and
desktop sizes (element boxes), the Kp bars and plot on the Kp range, the camera above the floor, the quality
levels, and a clear message for every malformed input. The physics checks are in tests/test_web.py."""
import json
import math

import pytest

from web_browser import OUT, ROOT, WEB

EXPORTS = ROOT / "data" / "export"
VS_MODES = ["PJS", "PLS", "IJS", "HJLS", "PLS_blind"]  # the variable-stiffness exports
NEED = 9  # of the 10 push times, for the default push
SIZES = ["390x844", "1000x700", "1400x980"]

BAD = {  # case -> what the page's message must name (web/test/drive_bad.mjs makes each)
    "missing_policy": ["export/PLS/policy.onnx", "not found"],
    "missing_deploy": ["export/PLS/deploy.json", "not found"],
    "not_json": ["export/PLS/deploy.json", "not valid JSON"],
    "wrong_sha256": ["export/PLS/policy.onnx", "policy_sha256"],
    "mixed_export": ["48 observations to 12 actions", "observation.size 52, action.size 16"],
    "wrong_action_size": ["export/PLS/deploy.json", "action.size 12"],
    "no_kp_range": ["export/PLS/deploy.json", "action.stiffness.kp_range is missing"],
    "empty_command_limits": ["export/PLS/deploy.json", "command_limits.vx is missing"],
    "short_start": ["export/PLS/deploy.json", "start.sim_qpos must be 19 numbers"],
    "other_model": ["assets/go2.xml", "model.sha256"],
    "bad_manifest": ["manifest.json", "pushes.default.force_n is missing"],
    "bad_table": ["tables/tracking.csv", 'column "ours_sd" is missing'],
}
STUCK = {"other_model", "bad_manifest", "bad_table"}  # files every mode needs: no other mode loads after them


@pytest.fixture(scope="module")
def page(web_page):
    return web_page


def _deploy(mode):
    return json.loads((EXPORTS / mode / "deploy.json").read_text())


# ---- item 1: a default push the variable-stiffness exports survive, the paper's one click away ----------
@pytest.mark.parametrize("mode", VS_MODES)
def test_every_variable_stiffness_export_survives_the_default_push(page, mode):
    d = page["info"]["manifest"]["pushes"]["default"]
    assert d == json.loads((WEB / "pushes.json").read_text())["default"]  # the build copied what the sweep chose
    trials = page["default_push"]["trials"][mode]
    for vx in d["speeds_mps"]:
        got = trials[str(vx) if str(vx) in trials else f"{vx:g}"]
        assert len(got) == len(d["times_s"]) == 10
        up = sum(not t["fell"] for t in got)
        assert up >= NEED, f"{mode} at {vx} m/s: recovered {up}/10 from {d['force_n']} N ({got})"
        # each trial ran until after_s past the push, unless it fell
        assert all(t["fell"] or t["ticks"] == round(t["t"] / 0.02) + round(d["duration_s"] / 0.02) + round(d["after_s"] / 0.02)
                   for t in got)


def test_default_push_is_the_form_and_the_papers_is_one_click(page):
    d, p = (page["info"]["manifest"]["pushes"][k] for k in ("default", "paper"))
    assert page["first_form"] == [f"{d['force_n']:g}", f"{d['angle_deg']:g}", f"{d['duration_s']:g}"]
    assert (d["force_n"], d["angle_deg"], d["duration_s"]) == (120, 90, 0.1)  # as chosen, README
    assert min(s["min_recovered"] for s in d["sweep"] if s["force_n"] <= d["force_n"]) >= NEED
    assert all(s["min_recovered"] < NEED for s in d["sweep"] if s["force_n"] > d["force_n"])  # the largest such
    same = page["default_push"]["same_as_fresh"]  # a trial from the saved walk is a fresh episode, to the bit
    assert same["ticks"][0] == same["ticks"][1] and same["trial"] == same["fresh"]
    during = page["paper_push"]["during"]
    assert during["pushing"] and during["status_box"].startswith(f"pushing: {p['force_n']:g} N push (the paper's)")
    note = page["paper_push"]["note"]
    assert f"Default: {d['force_n']:g} N toward its left for {d['duration_s']:g} s" in note and "9 of 10" in note
    assert f"{p['force_n']:g} N backward and to its right" in note and "PLS: 10/10" in note


# ---- item 2: keys act on the robot whatever has the focus, except a text field ---------------------------
def test_keys_act_on_the_robot_after_a_mouse_mode_change(page):
    k = page["ui"]["keys"]
    assert k["picked"]["mode"] == "IJS" and k["picked"]["ready"]
    sel = k["on_select"]  # X, ↑, ↑, W with the select focused: the command, not another policy
    assert sel["focus"] == "mode" and sel["mode"] == sel["select_value"] == "IJS" and sel["command"] == [0.3, 0, 0]
    assert sel["ticks"] == 0 and sel["error"] is None  # not reloaded
    assert k["on_slider"]["command"] == [0.3, 0, 0.2]  # ← ← on the yaw slider: +0.1 rad/s each, as the key says
    btn = k["on_button"]  # Space on the focused Reset button: a push, not a reset
    assert btn["pushing"] and btn["ticks"] == btn["before_ticks"] == 50
    assert k["in_field"]["command"] == [0.3, 0, 0.2]  # typing S into the force field is typing
    assert k["after_escape"]["command"] == [0.2, 0, 0.2] and k["after_escape"]["focus"] != "push-force"


# ---- issue 45: a command below the export's safe band stands, and the page says why ----------------------
def test_a_command_below_the_band_stands_and_the_page_says_why(page):
    d, band = page["ui"]["deadband"], _deploy("PJS")["command_deadband"]
    assert band["speed_mps"] > 0.1  # PJS seed 0 fell at 0.1 m/s in its slow-command check
    h = d["held"]
    assert h["command"] == [0.1, 0, 0] and h["command_sent"] == [0, 0, 0]
    note = h["drive_note"]  # W is a key: the reason shows under the view's drive buttons, not under the sliders
    assert h["command_note"] is None and note.startswith("Walking at 0.10 m/s is slower than the PJS policy")
    assert note.endswith("it stands still instead.")
    assert f"walking from {band['speed_mps']:g} m/s" in note and "command_deadband" in note
    assert not d["note"]["hidden"] and d["note"]["height"] > 0 and "→ standing" in d["clock"]
    assert h["status"] == "standing" and "below the safe band" in h["status_text"]
    assert abs(d["moved_m"]) < 0.05  # 2 s standing, not creeping forward at 0.1 m/s
    w = d["walking"]  # 0.2 m/s: held only where the band starts above it
    assert w["command"] == [0.2, 0, 0] and (w["command_sent"] == [0, 0, 0]) == (0.2 < band["speed_mps"])
    assert (w["drive_note"] is None) == (0.2 >= band["speed_mps"])
    chk = _deploy("PJS")["slow_check"]
    assert f"Slow-command check: {chk['falls']} of its {chk['runs']} runs" in d["mode_note"]


# ---- item 8: the push form refuses bad values; every malformed file says which file and field ----------
@pytest.mark.parametrize("case,field", [("negative_force", "force [N]"), ("zero_duration", "duration [s]"),
                                        ("empty_angle", "direction [°]"), ("huge_force", "force [N]")])
def test_push_form_refuses_bad_values(page, case, field):
    r = page["ui"]["push_form"][case]
    assert not r["pushing"] and r["status"] in ("standing", "walking"), r["status_text"]
    assert r["message"] and r["message"].startswith("Push refused: ") and field in r["message"], r["message"]
    assert r["push_msg"] == r["message"]  # said beside the Push button as well as under the form
    assert r["invalid"] == "true"
    good = page["ui"]["push_form"]["good"]
    assert good["pushing"] and good["message"] is None


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_shows_a_clear_message(page, case):
    b = page["bad"][case]
    assert b["error_box"], f"{case}: no message on the page"
    for s in BAD[case]:
        assert s in b["error_box"], f"{case}: {s!r} not in {b['error_box']!r}"
    assert b["overlay"] and b["error_box"] in b["overlay"]  # over the canvas too, not a frozen picture
    assert b["status_kind"] == "error" and not b["ready"] and not b["running"]
    assert b["page_errors"] == []  # handled, not an uncaught exception
    assert b["status_box"].startswith("not running")  # not stuck on "loading …"
    if case not in STUCK:  # the page stays usable: another export loads and runs
        assert b["recover"]["ok"] and b["recover"]["state"]["ticks"] == 25 and b["recover"]["state"]["error"] is None


def test_file_url_and_unknown_parameters(page):
    f = page["fallbacks"]["file"]  # opened from disk: modules cannot load; say so instead of "loading…"
    assert f["error_box"] and "served over HTTP" in f["error_box"] and "make demo" in f["error_box"]
    assert f["overlay"] == f["error_box"] and f["status"] == "error"
    u = page["fallbacks"]["unknown"]  # ?mode=NOPE&scenario=moon&quality=ultra: the defaults, with a notice
    assert u["ready"] and u["error"] is None and u["mode"] == u["select"] == "PLS"
    assert u["scenario"] == "flat" and u["quality"] == "auto" and u["page_errors"] == []
    for s in ['"NOPE"', "showing PLS", '"moon"', "showing flat", '"ultra"', "showing auto"]:
        assert s in u["notice_box"], (s, u["notice_box"])


# ---- item 3: the layout at a phone's, a laptop's and a desktop's size ------------------------------------
def _overlap(a, b) -> float:
    """Area [CSS px²] two boxes share."""
    w = min(a["x"] + a["w"], b["x"] + b["w"]) - max(a["x"], b["x"])
    h = min(a["y"] + a["h"], b["y"] + b["h"]) - max(a["y"], b["y"])
    return max(0.0, w) * max(0.0, h)


def _inside(inner, outer, tol=0.5) -> bool:
    return (inner["x"] >= outer["x"] - tol and inner["y"] >= outer["y"] - tol and
            inner["x"] + inner["w"] <= outer["x"] + outer["w"] + tol and inner["y"] + inner["h"] <= outer["y"] + outer["h"] + tol)


def _no_overlaps(items, what):
    shown = [b for b in items if b["visible"]]
    for i, a in enumerate(shown):
        for b in shown[i + 1:]:
            assert _overlap(a, b) < 1.0, f"{what}: {a['id']} and {b['id']} overlap ({a}, {b})"


@pytest.mark.parametrize("size", SIZES)
def test_layout_holds_at_each_size(page, size):
    L = page["layouts"][size]
    vw, vh = L["viewport"]
    assert f"{vw}x{vh}" == size
    assert L["scroll_width"] <= vw, f"sideways scroll: the page is {L['scroll_width']} px wide in a {vw} px window"
    for group in ("blocks", "panel", "tables", "touch", "overlays"):
        _no_overlaps(L[group], f"{size} {group}")
    for b in L["blocks"] + L["panel"] + L["tables"]:
        assert b["visible"] and b["x"] >= -0.5 and b["x"] + b["w"] <= vw + 0.5, f"{size}: {b['id']} leaves the window"
    view = next(b for b in L["blocks"] if b["id"] == "viewbox")
    assert all(_inside(o, view) for o in L["overlays"]), f"{size}: the clock, camera box or status is off the view"
    results = next(b for b in L["blocks"] if b["id"] == "results")
    assert all(_inside(t, results) for t in L["tables"]), f"{size}: a results table sticks out of its box"
    assert len(L["tracks"]) == 12 and min(t["w"] for t in L["tracks"]) >= 60, f"{size}: Kp bars too short to read"
    assert L["plot"][0]["w"] >= 300 and L["plot"][0]["h"] >= 120
    assert len(L["touch"]) == 8  # push, the paper's push, 10 pushes, five drive buttons: touch-sized
    assert all(b["w"] >= 44 and b["h"] >= 40 for b in L["touch"]), L["touch"]
    push = next(b for b in L["touch"] if b["id"] == "push-btn")
    assert push["y"] + push["h"] <= vh and push["y"] - (view["y"] + view["h"]) <= 30  # right under the view, on screen
    assert (OUT / f"layout_{size}.png").stat().st_size > 20_000 and (OUT / f"screen_{size}.png").stat().st_size > 20_000


def test_readme_screenshots_were_written(page):
    import matplotlib.image as mpimg

    for name, (h, w) in {"desktop": (980, 1400), "phone": (844, 390)}.items():
        img = mpimg.imread(OUT / f"screenshot_{name}.png")
        assert img.shape[:2] == (h, w) and img[..., :3].std() > 0.05


# ---- item 4: Kp bars on the Kp range, the floor marked; Kp over time per group, the push shaded -----------
@pytest.mark.parametrize("mode", ["PLS", "HJLS", "P20"])
def test_kp_bars_and_plot(page, mode):
    r = page["ui"]["kp"][mode]
    lo, hi = page["info"]["manifest"]["kp_axis_min"], page["info"]["manifest"]["kp_axis_max"]
    assert (lo, hi) == (20, 60)
    assert f"floor {lo:g}" in r["axis"] and f"{hi:g} N·m/rad" in r["axis"]
    kp = r["kp"]
    for b in r["bars"]:
        v = kp[b["index"]]
        assert b["floor_mark"] and b["text"] == f"{v:.1f}"
        assert b["frac"] == pytest.approx(min(1, max(0, (v - lo) / (hi - lo))), abs=1e-4)
        assert b["at_floor"] == (v <= lo + 1e-3)
    st = _deploy(mode)["action"]["stiffness"]
    plot = r["plot"]
    want_groups = ["all joints"] if st["kind"] == "fixed" else st["group_names"]
    assert plot["groups"] == want_groups and all(g in r["legend"] for g in want_groups) and "push" in r["legend"]
    assert plot["n"] == 160 and plot["t1"] == pytest.approx(3.2)  # 100 + 60 ticks, one row each
    assert plot["push_windows"] == [[pytest.approx(2.02), pytest.approx(2.1)]]  # ticks 100-104, t at each tick's end
    if st["kind"] == "fixed":
        assert all(b["at_floor"] for b in r["bars"]) == (st["kp"] == lo) and plot["last"] == [st["kp"]]
    else:  # each line: the mean Kp of the joints its group sets
        for g, row in enumerate(st["membership"]):
            js = [j for j, w in enumerate(row) if w]
            assert plot["last"][g] == pytest.approx(sum(kp[j] for j in js) / len(js), rel=1e-9)


# ---- item 9: the camera stays above the floor, resets, says how -------------------------------------------
def test_camera_stays_above_the_floor_and_resets(page):
    c = page["ui"]["camera"]
    d = c["after_drag"]  # dragged far past looking up from below
    assert d["camera_z"] > d["target_z"] >= 0.05, d
    z = c["zoomed"]
    assert d["distance"] < z["distance"] <= 6 + 1e-6  # zoomed out to the limit, not beyond
    for v in (c["reset"], c["button"]):  # C key, ⟲ button: back behind the robot
        assert v["camera_z"] == pytest.approx(0.7) and v["target_z"] == pytest.approx(0.28)
    assert "drag" in c["hint"] and "zoom" in c["hint"]


# ---- item 7: quality levels; auto on a software renderer is low; the rate is shown ----------------------
def test_quality_levels_and_the_rate_shown(page):
    q = page["ui"]["quality"]
    assert (q["low"]["pixel_ratio"], q["low"]["shadows"]) == (0.5, False)
    assert (q["medium"]["pixel_ratio"], q["medium"]["shadows"]) == (1, False)
    assert q["high"]["shadows"] and q["high"]["pixel_ratio"] >= 1.5
    assert q["low"]["buffer"][0] * 2 == q["medium"]["buffer"][0]
    assert "SwiftShader" in q["auto"]["renderer"] and q["auto"]["quality"] == "low"  # headless: software WebGL
    assert "× real time" in q["clock"] and "fps" in q["clock"], q["clock"]
    assert q["running"]["running"] and q["running"]["speed"]["factor"] > 0


# ---- item 5: the Go2's own look, menagerie's meshes on the simulated bodies -------------------------------
def test_go2_meshes_are_drawn_on_the_bodies(page, web_dist):
    if not (web_dist / "assets" / "go2_meshes.bin").exists():
        pytest.skip("no web/.go2_meshes/go2_meshes.bin in this checkout (make web-meshes fetches it from PyPI)")
    man = page["info"]["manifest"]["meshes"]
    lic = (web_dist / man["license"]).read_text()
    assert "Unitree Robotics" in lic and "Redistribution and use" in lic  # BSD-3-Clause, its notice kept
    first, spheres, meshes = page["looks"]["first"], page["looks"]["spheres"], page["looks"]["meshes"]
    assert first["look"] == "meshes" and first["body_meshes"] == 33 and first["drawn_geoms"] == 0  # meshes; the view's floor
    assert spheres["look"] == "spheres" and spheres["body_meshes"] == 0 and spheres["drawn_geoms"] > 20
    assert meshes == {**first, **{k: meshes[k] for k in ("camera_z", "distance", "camera", "target")}}
    assert "Menagerie" in page["looks"]["footer"] and "BSD-3-Clause" in page["looks"]["footer"]
    bad = page["fallbacks"]["bad_meshes"]  # a mesh file that does not parse: the spheres and a notice, still running
    assert bad["ready"] and bad["error"] is None and bad["view"]["look"] == "spheres" and bad["page_errors"] == []
    assert "assets/go2_meshes.bin" in bad["notice_box"] and "spheres" in bad["notice_box"]


# ---- issue 48 -------------------------------------------------------------------------------------------
ALL_MODES = ["P20", "P50", "PJS", "PLS", "IJS", "HJLS", "PLS_blind"]


@pytest.mark.parametrize("mode", ALL_MODES)
def test_a_tap_of_up_from_standstill_does_not_topple_it(page, mode):
    """One ▲ from standstill (0.1 m/s), 5 s; then ▲ until the robot is sent a walk, 4 s more: no fall by itself."""
    r, band = page["ui"]["slow_taps"][mode], _deploy(mode)["command_deadband"]["speed_mps"]
    first = r["first"]
    assert first["command"] == [0.1, 0, 0]
    held = band is not None and 0.1 < band
    assert (first["command_sent"] == [0, 0, 0]) == held and first["status"] == ("standing" if held else "walking")
    assert (first["drive_note"] is not None) == held  # said under the drive buttons, beside the ▲ that caused it
    assert not r["after_first"]["fell"], r["after_first"]["status_text"]
    w = r["walking"]
    assert w["command_sent"][0] > 0 and (band is None or w["command_sent"][0] >= band) and w["drive_note"] is None
    assert not r["after_walk"]["fell"] and r["after_walk"]["status"] == "walking", r["after_walk"]["status_text"]


def test_the_status_says_standing_walking_pushed_recovered_or_fell(page):
    assert page["first_state"]["status"] == "standing" and page["first_state"]["status_box"] == "standing"  # command 0
    assert page["walks"]["PLS"]["page"]["status"] == "walking"
    ui = page["ui_push"]
    assert [ui["during"]["status"], ui["after"]["status"], ui["fell"]["status"]] == ["pushed", "recovered", "fell"]


def test_the_floor_does_not_end(page, web_dist):
    """30 s at 1 m/s: ≈ 27 m out, where the old 40 m floor had ended; the floor is under the camera, and the
    picture's lower part is floor, not the sky colour."""
    import matplotlib.image as mpimg
    import numpy as np

    r = page["ui"]["far_walk"]
    assert r["x"] > 22 and not r["fell"], (r["x"], r["status_text"])
    fl, target = r["view"]["floor"], r["view"]["target"]
    assert all(abs(fl["center"][i] - target[i]) <= 0.5 + 1e-9 for i in (0, 1))  # whole tiles under the camera target
    assert fl["size"] / 2 >= fl["fog_far"] + 6  # past the fog from as far out as the camera may go
    img = mpimg.imread(OUT / "far_walk.png")[..., :3]
    sky = np.array([0xc9, 0xd3, 0xdc]) / 255
    lower = img[int(0.75 * img.shape[0]):]
    assert np.abs(lower - sky).sum(axis=-1).mean() > 0.3, "the lower quarter of the view is the background: no floor"


def test_the_rough_ground_does_not_end(page):
    """Rough ground, HJLS walking on past the 7 m patch sim2sim lays: steps all around and ahead, as at the start."""
    samples = page["ui"]["rough_walk"]
    assert samples[0]["moved"] >= 0 and samples[-1]["moved"] > 0
    assert min(s["near"] for s in samples) >= 20  # steps within 1.5 m of the trunk all along
    assert samples[-1]["x"] > 9 and not samples[-1]["fell"], samples[-1]  # HJLS walks on, 3 m past the patch's end
    far = [s for s in samples if s["x"] > 5.5]
    assert all(s["ahead"] >= 20 for s in far)  # past sim2sim's patch (x < 6.3 m): more steps 1-4 m ahead
    assert sum(s["contacts"] for s in samples if s["moved"] > 0) > 0  # the feet meet steps after steps have moved


@pytest.mark.parametrize("size", SIZES)
def test_messages_show_beside_the_control_that_caused_them(page, size):
    L = page["layouts"][size]
    vh = L["viewport"][1]
    m = L["visitor"]["messages"]
    shown = (("refused", m["refused"]["msg"], m["refused"]["button"]), ("held", m["held"]["note"], m["held"]["button"]))
    for what, box, button in shown:
        assert box["visible"], f"{size}: no {what} message"
        gap = box["y"] - (button["y"] + button["h"])
        assert 0 <= gap <= 120, f"{size}: the {what} message is not under its button ({box}, {button})"
        assert box["y"] + box["h"] <= vh, f"{size}: the {what} message is off screen"
    assert m["refused"]["msg"]["text"].startswith("Push refused: force [N]")
    assert m["held"]["note"]["text"].startswith("Walking at 0.10 m/s is slower than the PLS policy")
    assert not m["refused"]["state"]["pushing"] and m["held"]["state"]["status"] == "standing"
    _no_overlaps(L["touch"] + L["notes"], f"{size} touch strip and its messages")


@pytest.mark.parametrize("size", SIZES)
def test_drag_the_robot_to_push_it(page, size):
    """Press on the trunk and pull: a force proportional to the pull, shown as the arrow; no orbit; let go: over."""
    d = page["layouts"][size]["visitor"]["drag"]
    f = [p["push_force"] for p in d["pulled"]]
    assert all(p["pushing"] and p["status"] == "pushed" for p in d["pulled"]), [p["status_text"] for p in d["pulled"]]
    n = [math.hypot(*v[:2]) for v in f]
    assert n[0] > 5 and n[1] / n[0] == pytest.approx(2, rel=0.25), n  # twice the pull, twice the force
    assert f[1][0] > 0  # pulled toward +screen x, the camera behind-right: +world x comes out positive
    for p, v in zip(d["pulled"], n):
        a = p["view"]["arrows"][0]
        assert a["visible"] and a["head"] and a["force_n"] == pytest.approx(v) and a["length"] == pytest.approx(v / 250 + 0.16)
    b, a = d["before"], d["pulled"][1]["view"]  # the camera kept its angle and distance: it did not orbit
    def off(v):
        return [c - t for c, t in zip(v["camera"], v["target"])]

    assert off(a) == pytest.approx(off(b), abs=1e-6)
    assert not d["released"]["pushing"] and d["released"]["drag"] is None
    text = d["after"]["status_text"]  # 3.2 s after letting go: recovered from the drag, its peak named
    assert d["after"]["status"] == "recovered" and text.startswith(f"recovered from the {round(max(n))} N drag"), text


@pytest.mark.parametrize("size", SIZES)
def test_two_modes_side_by_side_take_the_same_push(page, size):
    s = page["layouts"][size]["visitor"]["side_by_side"]
    p = s["pushed"]
    assert p["twin"]["mode"] == "P20" and p["pushing"] and p["twin"]["pushing"]
    assert [math.hypot(*f[:2]) for f in (p["push_force"], p["twin"]["push_force"])] == pytest.approx([120, 120])
    assert [t["text"].split(":")[0] for t in p["tags"]] == ["PLS", "P20"] and all("pushed" in t["text"] for t in p["tags"])
    v = p["view"]
    for t in p["tags"]:  # each name over its robot, inside the view
        assert v["x"] <= t["x"] and t["x"] + t["w"] <= v["x"] + v["w"], (t, v)
        assert v["y"] <= t["y"] and t["y"] + t["h"] <= v["y"] + v["h"], (t, v)
    assert p["tags"][0]["x"] < p["tags"][1]["x"]  # the second one drawn to the first one's left, seen from behind-right
    a = s["after"]
    assert a["status"] in ("recovered", "fell") and a["twin"]["status"] in ("recovered", "fell")


@pytest.mark.parametrize("size", SIZES)
def test_ten_pushes_button_at_each_size(page, size):
    t = page["layouts"][size]["visitor"]["ten_pushes"]
    s = t["started"]
    assert s["protocol_running"] and s["command"] == [0.3, 0, 0] and s["ticks"] == 0
    one = t["one"]
    assert len(one["protocol"]["results"]) == 1 and one["protocol"]["trial"] == 1
    assert one["protocol_line"].startswith("10 pushes: push 2/10") and "recovered so far: PLS " in one["protocol_line"]
    line, button, vh = one["line"], one["button"], page["layouts"][size]["viewport"][1]
    assert line["visible"] and 0 <= line["y"] - (button["y"] + button["h"]) <= 160 and line["y"] + line["h"] <= vh
    assert not t["stopped"]["protocol_running"] and "Stopped" in t["stopped"]["protocol_line"]


def test_ten_pushes_runs_the_papers_protocol():
    """The page's protocol constants are vs_paper's push test's (evaluate.push_trials, randomization.PUSH_TEST)."""
    from vs_paper import randomization

    pt = randomization.PUSH_TEST
    src = (WEB / "src" / "protocol.js").read_text()
    want = (f"force_n: [{pt.force[0]:g}, {pt.force[1]:g}]", f"push_step: [{pt.first_step[0]}, {pt.first_step[1]}]",
            f"duration_s: {pt.duration_steps * 0.02:g}", "speed_mps: 0.3", "episode_s: 5", "angle_deg: [0, 360]")
    for w in want:
        assert w in src, w
    assert pt.angle is None and pt.interval == 0  # a random direction, one push per episode


def test_ten_pushes_to_the_end_side_by_side(page):
    r = page["ui"]["ten_pushes"]
    pr, end = page["info"]["protocol"], r["end"]
    p = end["protocol"]
    assert p["done"] and not end["protocol_running"] and len(p["results"]) == 10 and p["seed"] == 7
    for x in p["results"]:
        assert pr["force_n"][0] <= x["force_n"] <= pr["force_n"][1] and 0 <= x["angle_deg"] < 360
        assert pr["push_step"][0] <= x["step"] <= pr["push_step"][1] and x["duration_s"] == 0.1 and x["frame"] == "world"
        assert len(x["recovered"]) == 2  # both robots took the same push
    score = [sum(x["recovered"][i] for x in p["results"]) for i in (0, 1)]
    assert p["score"] == score
    assert end["protocol_line"] == f"10 pushes done: recovered PLS {score[0]}/10, P20 {score[1]}/10."
    assert score[0] >= score[1]  # the paper's claim on this draw: PLS recovers at least as often as P20


def test_quality_adapts_or_says_it_cannot(page):
    q = page["ui"]["quality"]
    m = q["manual_high"]  # chosen by hand and too slow on software WebGL: said beside the clock
    assert m["view"]["quality"] == "high" and m["rate_warning"] and "high quality is too slow here" in m["rate_warning"]
    assert "fps" in m["rate_text"] and m["rate_warning"] in m["rate_text"]
    a = q["auto_from_high"]  # auto, started at high, stepped down
    assert a["quality"] == "auto" and a["view"]["quality"] in ("low", "medium")
    assert a["option"] == f"auto ({a['view']['quality']})"
    assert a["rate_text"] and "fps" in a["rate_text"]
    if a["rate_warning"]:  # even low too slow on this machine: it says so instead of a silent number
        assert a["view"]["quality"] == "low" and a["rate_warning"].startswith("Too slow here even at low quality")


def test_push_arrow_scales_with_the_force_and_has_a_head(page):
    import matplotlib.image as mpimg

    a = page["ui"]["arrow"]
    one, two = a["120"]["arrows"][0], a["240"]["arrows"][0]
    assert one["visible"] and one["head"] and two["visible"] and two["head"]
    assert one["length"] == pytest.approx(120 / 250 + 0.16) and two["length"] == pytest.approx(240 / 250 + 0.16)
    img = mpimg.imread(OUT / "arrow_120.png")[..., :3]  # at the page's own (low) quality: a thick red shape
    red = (img[..., 0] > 0.6) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)
    assert a["120"]["quality"] == "low" and red.sum() > 2000, red.sum()  # measured: 7,231 px of the 521 × 952 view


def test_ijs_kp_one_joint_type_at_a_time(page):
    r = page["ui"]["kp"]["IJS"]
    assert r["filter"] == [["hip", "true"], ["thigh", "false"], ["calf", "false"]]
    assert r["plot"]["shown"] == ["FR_hip", "FL_hip", "RR_hip", "RL_hip"] and len(r["plot"]["groups"]) == 12
    assert r["thigh"]["plot"] == ["FR_thigh", "FL_thigh", "RR_thigh", "RL_thigh"]
    assert r["thigh"]["legend"] == "FR_thighFL_thighRR_thighRL_thighpush"  # four lines in four colours, and the push
    assert page["ui"]["kp"]["PLS"]["filter_hidden"]  # four groups: all at once, no buttons


def test_links_to_the_paper_the_repository_and_the_licence(page, web_dist):
    import tomllib

    html = (web_dist / "index.html").read_text()
    assert 'href="https://arxiv.org/abs/2502.09436"' in html  # the paper, as docs/model.md cites it
    assert 'href="README.md"' in html and (web_dist / "README.md").read_text() == (ROOT / "README.md").read_text()
    lic = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["license"]
    assert f'href="https://spdx.org/licenses/{lic}.html">{lic}</a>' in html
    for f in ("vendor/LICENSES.txt", "assets/go2_meshes.LICENSE.txt"):
        assert f'href="{f}"' in html and (web_dist / f).is_file()
    for size in SIZES:  # shown at every size
        links = page["layouts"][size]["links"]
        assert len(links) == 5 and all(a["visible"] for a in links), (size, links)


def test_assets_are_sent_compressed_and_the_first_load_counts_bytes(page, web_dist):
    t = page["transfer"]
    assert t["wasm"]["encoding"] == "gzip" and t["wasm"]["vary"] == "accept-encoding"
    assert t["wasm"]["bytes"] == (web_dist / "vendor/ort/ort-wasm-simd-threaded.wasm").stat().st_size
    sent, read = sum(e["sent"] for e in t["entries"]), sum(e["read"] for e in t["entries"])
    assert read > 20 * 2**20 and sent < 0.5 * read, (sent, read)  # measured: 8.1 of 27.8 MiB
    for f in ("vendor/mujoco/mujoco_wasm.js", "vendor/ort/ort-wasm-simd-threaded.wasm", "assets/go2_meshes.bin"):
        assert (web_dist / f"{f}.gz").stat().st_size < (web_dist / f).stat().st_size
    log = t["load_log"]  # the progress bar: bytes read of the bytes expected, rising to the whole
    assert len(log) > 10 and all(b[0] >= a[0] for a, b in zip(log, log[1:])) and log[-1][0] == log[-1][1] > 20 * 2**20
