"""The console's page in a real browser: Debian's headless Chromium driven by Selenium
(chromium, chromium-driver, python3-selenium) against ``sylva console`` on a small simulated
stand. It loads the page (no JavaScript error), clicks three trees and sees them listed in
that order, draws a polygon that turns an obstacle area free and sees the occupancy change
(and the saved GeoJSON), plans, runs a one-tree mission to "grabbed" (reloading the page
mid-mission: the reconnected page gets the current state), and presses STOP during a second
run, on the machine behind the HEAP CAN bus, and sees the machine stop. On a real airborne
scan it sees the tree detection's warnings on the page. Screenshots go to
SYLVA_CONSOLE_SCREENSHOTS (default <build>/console_screenshots)."""
import json
import os
import shutil
import sys
import tempfile
import time

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "python"))

pytest.importorskip("fastapi", reason="the console needs python3-fastapi (scripts/debian-packages.txt)")
webdriver = pytest.importorskip("selenium.webdriver", reason="browser tests need python3-selenium")
if not (shutil.which("chromium") and shutil.which("chromedriver")):
    pytest.skip("browser tests need Debian's chromium and chromium-driver (scripts/debian-packages.txt)",
                allow_module_level=True)

from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

import console_setup  # noqa: E402
from sylva.console.client import ConsoleClient  # noqa: E402

#: Chromium flags that work on this machine (headless, root, closed network).
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-dev-shm-usage", "--window-size=1400,900"]


def screenshot_dir():
    d = os.environ.get("SYLVA_CONSOLE_SCREENSHOTS") or os.path.join(
        os.environ.get("SYLVA_BUILD_DIR", tempfile.gettempdir()), "console_screenshots")
    os.makedirs(d, exist_ok=True)
    return d


def wait_for(cond, timeout_s, what, period_s=0.2):
    t_end = time.monotonic() + timeout_s
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() > t_end:
            raise AssertionError("timed out after {} s waiting for {}".format(timeout_s, what))
        time.sleep(period_s)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return console_setup.fresh_copy(tmp_path_factory.mktemp("browser"))


@pytest.fixture(scope="module")
def server(folder):
    with console_setup.running_console(folder) as (url, proc):
        yield url


@pytest.fixture(scope="module")
def browser():
    options = webdriver.ChromeOptions()
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="sylva-chromium-")
    options.add_argument("--user-data-dir=" + profile)
    options.binary_location = shutil.which("chromium")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def js_errors(driver):
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def open_page(driver, url):
    driver.get(url)
    wait_for(lambda: driver.execute_script("return document.body.dataset.ready === '1'"), 30, "the page to load")


def click_map_at(driver, x, y):
    """A click on the map at map position (x, y) (metres)."""
    px, py = driver.execute_script("return sylvaConsole.toPixel(arguments[0], arguments[1])", x, y)
    el = driver.find_element(By.ID, "map")
    w, h = el.size["width"], el.size["height"]
    ActionChains(driver).move_to_element_with_offset(el, int(round(px - w / 2)), int(round(py - h / 2))).click().perform()


def click_tree(driver, tree_id):
    """A click on a tree's symbol (zoomed in on it, so no neighbour's symbol covers it)."""
    x, y = driver.execute_script("sylvaConsole.map.closePopup(); const t = sylvaConsole.trees.find(t => t.id === "
                                 "arguments[0]); sylvaConsole.map.setView([t.y, t.x], 5, {animate: false}); "
                                 "return [t.x, t.y]", tree_id)
    click_map_at(driver, x, y)


# The lists are redrawn as the live state comes in: read them in one script call.
def harvest_ids(driver):
    return driver.execute_script("return Array.from(document.querySelectorAll('#harvest li')).map(li => li.dataset.id)")


def mission_tree_phase(driver, tree_id):
    return driver.execute_script("const r = Array.from(document.querySelectorAll('#mission-trees tr'))"
                                 ".find(r => r.dataset.id === arguments[0]); return r ? r.dataset.phase : null", tree_id)


def remove_listed(driver, tree_id):
    """Clicks the remove button of a listed tree (again if the list was redrawn under the click)."""
    for _ in range(3):
        buttons = driver.find_elements(By.CSS_SELECTOR, "#harvest li[data-id='{}'] button[data-a='rm']".format(tree_id))
        if not buttons:
            break
        try:
            buttons[0].click()
        except Exception:  # a stale button: the list was redrawn
            pass
        try:
            wait_for(lambda: tree_id not in harvest_ids(driver), 10, "tree {} removed".format(tree_id))
            return
        except AssertionError:
            continue
    assert tree_id not in harvest_ids(driver), (tree_id, harvest_ids(driver),
                                                driver.find_element(By.ID, "messages").text)


def data_of(driver, element_id, key):
    return driver.execute_script("return document.getElementById(arguments[0]).dataset[arguments[1]]", element_id, key)


def test_page_loads_without_errors(browser, server):
    open_page(browser, server)
    assert js_errors(browser) == []
    assert browser.find_elements(By.CSS_SELECTOR, "img.leaflet-image-layer")
    assert browser.execute_script("return Object.keys(sylvaConsole.treeMarkers).length") > 20
    assert browser.find_elements(By.CSS_SELECTOR, "canvas.leaflet-zoom-animated")  # trees drawn on a canvas
    assert "m" in browser.find_element(By.CSS_SELECTOR, ".leaflet-control-scale-line").text
    browser.save_screenshot(os.path.join(screenshot_dir(), "console_loaded.png"))


def test_click_three_trees_in_order(browser, server, folder):
    targets = console_setup.mission_tree_ids(folder, 2)  # the two the mission runs below
    assert len(targets) == 2
    trees = ConsoleClient(server).get("/api/trees")["trees"]
    other = [t["id"] for t in trees if t["id"] not in targets and t["dbh_m"]][len(trees) // 3]
    order = [targets[0], other, targets[1]]
    for tid in order:
        click_tree(browser, tid)
        wait_for(lambda: tid in harvest_ids(browser), 10, "tree {} in the list".format(tid))
    assert harvest_ids(browser) == order
    popup = browser.find_element(By.CSS_SELECTOR, ".leaflet-popup-content").text
    assert order[-1] in popup and "DBH" in popup and "score" in popup
    assert [t["id"] for t in ConsoleClient(server).get("/api/state")["harvest"]] == order
    assert js_errors(browser) == []


def test_draw_polygon_frees_an_obstacle_area(browser, server, folder):
    centre, _ = console_setup.obstacle_square(folder)
    c = ConsoleClient(server)
    assert c.get("/api/cell?x={}&y={}".format(*centre))["layers"]["occupancy"] == 1.0
    before = int(data_of(browser, "occupancy-stats", "obstacle"))
    browser.execute_script("sylvaConsole.map.closePopup(); "
                           "sylvaConsole.map.setView([arguments[1], arguments[0]], 3, {animate: false})",
                           float(centre[0]), float(centre[1]))
    browser.find_element(By.CSS_SELECTOR, "#correction-mode option[value='traversable']").click()
    browser.find_element(By.ID, "draw-correction").click()
    for x, y in console_setup.square(centre, 0.8):
        click_map_at(browser, x, y)
    browser.find_element(By.ID, "finish-correction").click()
    wait_for(lambda: int(data_of(browser, "occupancy-stats", "obstacle")) < before, 30,
             "the occupancy to change")
    assert c.get("/api/cell?x={}&y={}".format(*centre))["layers"]["occupancy"] == 0.0
    with open(os.path.join(folder, "corrections.geojson")) as f:
        saved = json.load(f)
    assert len(saved["features"]) == 1 and saved["features"][0]["properties"]["mode"] == "traversable"
    ring = saved["features"][0]["geometry"]["coordinates"][0]
    assert all(abs(p[0] - centre[0]) < 1.0 and abs(p[1] - centre[1]) < 1.0 for p in ring), (centre, ring)
    browser.save_screenshot(os.path.join(screenshot_dir(), "console_correction.png"))
    browser.execute_script("sylvaConsole.map.fitBounds(sylvaConsole.overlays.elevation.getBounds())")
    assert js_errors(browser) == []


def test_plan_every_listed_tree(browser, server):
    browser.find_element(By.ID, "plan").click()
    n = len(harvest_ids(browser))
    rows = "return Array.from(document.querySelectorAll('#plan-results tr[data-id]'))" \
           ".map(r => [r.dataset.id, r.dataset.status, r.textContent])"
    wait_for(lambda: len(browser.execute_script(rows)) == n, 120, "a plan result per tree")
    results = browser.execute_script(rows)
    assert [r[0] for r in results] == harvest_ids(browser)
    assert "success" in [r[1] for r in results]
    for _, status, text in results:  # the approach pose and path, or why there is none
        assert ("approach" in text and "path" in text) if status == "success" else "candidates" in text
    browser.save_screenshot(os.path.join(screenshot_dir(), "console_plan.png"))


def test_one_tree_mission_to_grabbed_and_reconnect(browser, server):
    ids = harvest_ids(browser)
    first = ids[0]
    for tid in ids[1:]:  # a reduced mission: one tree
        remove_listed(browser, tid)
    assert harvest_ids(browser) == [first]
    browser.find_element(By.ID, "mission-start").click()
    wait_for(lambda: mission_tree_phase(browser, first) in ("driving", "scanning", "grabbing", "grabbed", "skipped"),
             300, "the machine to drive")
    assert mission_tree_phase(browser, first) != "skipped", browser.find_element(By.ID, "mission-trees").text
    # A browser that reconnects mid-mission gets the current state, the driven path included.
    browser.refresh()
    wait_for(lambda: browser.execute_script("return document.body.dataset.ready === '1'"), 30, "the page to reload")
    wait_for(lambda: browser.execute_script("return sylvaConsole.mission.path.length") > 0, 10, "the driven path")
    assert mission_tree_phase(browser, first) is not None
    wait_for(lambda: mission_tree_phase(browser, first) in ("grabbed", "skipped"), 600, "the tree's outcome", 0.5)
    browser.save_screenshot(os.path.join(screenshot_dir(), "console_mission.png"))
    assert mission_tree_phase(browser, first) == "grabbed", browser.find_element(By.ID, "mission-trees").text
    wait_for(lambda: browser.find_element(By.ID, "mission-phase").text.startswith("finished"), 60, "the mission's end")
    # The reloaded page and a second client (the API) hold the same history of the run.
    api = ConsoleClient(server).get("/api/mission")
    expected = [api["run"], len(api["events"]), len(api["path"])]
    assert expected[1] > 10 and expected[2] > 10
    wait_for(lambda: browser.execute_script("const m = sylvaConsole.mission; return [m.run, m.events.length, "
                                            "m.path.length]") == expected, 10, "the page to hold the run's history")
    assert browser.execute_script("return sylvaConsole.updates") > 10
    assert js_errors(browser) == []


def test_stop_during_a_second_run_over_can(browser, server, folder):
    first, second = console_setup.mission_tree_ids(folder, 2)
    assert harvest_ids(browser) == [first]
    remove_listed(browser, first)
    click_tree(browser, second)
    wait_for(lambda: harvest_ids(browser) == [second], 10, "the second tree listed")
    # This run's machine is behind the HEAP CAN bus: the STOP crosses the bus.
    browser.find_element(By.CSS_SELECTOR, "#mission-machine option[value='can']").click()
    browser.find_element(By.ID, "mission-start").click()

    def driving():
        speed = data_of(browser, "mission-speed", "speed")
        assert mission_tree_phase(browser, second) != "skipped", browser.find_element(By.ID, "mission-trees").text
        return mission_tree_phase(browser, second) == "driving" and speed and abs(float(speed)) > 0.2

    wait_for(driving, 300, "the machine to drive at speed")
    browser.find_element(By.ID, "mission-stop").click()
    wait_for(lambda: data_of(browser, "mission-mode", "mode") == "safe_stop", 10,
             "the safe stop")
    m = ConsoleClient(server).get("/api/mission/state")
    assert m["machine"] == "can"
    stop = m["state"]["stop"]
    # The machine behind the bus is in its safe stop within one control cycle of the STOP.
    assert stop["engaged_cycle"] == stop["requested_cycle"]
    assert stop["safe_stop_cycle"] is not None and stop["safe_stop_cycle"] - stop["requested_cycle"] <= 1, stop
    wait_for(lambda: abs(float(data_of(browser, "mission-speed", "speed"))) < 0.02, 20,
             "the machine to stand")
    assert "operator STOP" in browser.find_element(By.ID, "mission-status").text
    browser.save_screenshot(os.path.join(screenshot_dir(), "console_stop.png"))
    browser.find_element(By.ID, "mission-resume").click()
    wait_for(lambda: data_of(browser, "mission-mode", "mode") == "autonomous", 20,
             "the machine released")
    browser.find_element(By.ID, "mission-abort").click()
    wait_for(lambda: browser.find_element(By.ID, "mission-phase").text.startswith("aborted"), 60, "the mission aborted")
    assert os.path.getsize(os.path.join(folder, "console_mission", "can_bus.log")) > 10000  # the recorded bus
    assert js_errors(browser) == []


def test_the_tree_detection_warnings_are_on_the_page(browser, tmp_path):
    # A real airborne scan (data sylva did not make): `sylva console --cloud` maps it and
    # detects it as `sylva detect` does, which finds (almost) no trunk under the crowns and says
    # why; the page shows those sentences and keeps them (the short-lived messages do not).
    real = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(HERE, "..", "..", "..", "shared", "data", "real")
    cloud = os.path.join(real, "lidr_topography.las")
    if not os.path.isfile(cloud):
        pytest.skip("the real scans are not in {} (set SYLVA_REAL_DATA_DIR)".format(real))
    with console_setup.running_console(str(tmp_path / "topo"), "--cloud", cloud, timeout_s=300) as (url, _):
        warnings = ConsoleClient(url).get("/api/trees")["warnings"]
        assert any("airborne" in w for w in warnings), warnings
        open_page(browser, url)
        time.sleep(7)  # longer than a message stays
        box = browser.find_element(By.ID, "trees-warnings")
        assert box.is_displayed()
        shown = browser.execute_script("return Array.from(document.querySelectorAll('#trees-warnings li'))"
                                       ".map(li => li.textContent)")
        assert shown == warnings
        browser.save_screenshot(os.path.join(screenshot_dir(), "console_detection_warnings.png"))
        assert js_errors(browser) == []
