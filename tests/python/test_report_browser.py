"""report.html in a real browser: headless Chromium driven by Selenium.

Checks that the page runs without JavaScript errors, that the dynamics player draws
non-blank frames that change while it plays, that pause stops it and the scrubber moves
it, and that the table sorts and filters. Screenshots go to
`target/report-screenshots/` (looked at by hand; see the README).

Needs Debian's `chromium` and `chromium-driver` (scripts/test installs them when run as
root) and `selenium` (scripts/test-python installs it into its venv). Missing, the test
fails rather than skips: a browser test that does not run proves nothing.
"""

import pathlib
import shutil
import subprocess
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
SHOTS = REPO / "target" / "report-screenshots"


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("report")
    subprocess.run(
        ["cargo", "run", "--release", "-q", "--", "sweep", "--methods", "backward-euler,xpbd,symplectic-euler,reference",
         "--iterations", "xpbd=3,7", "--dt", "0.01,0.02", "--stiffness", "1e3", "--horizon", "5",
         "--reference-window", "2", "--out", str(out)],
        cwd=REPO, check=True, capture_output=True,
    )
    return out / "report.html"


@pytest.fixture(scope="module")
def browser():  # type: ignore[no-untyped-def]
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    binary = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    assert binary and driver_path, "install chromium and chromium-driver (scripts/test does, as root)"
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,1000"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    yield driver
    driver.quit()


def canvas_pixels(driver) -> list[int]:  # type: ignore[no-untyped-def]
    """The player's canvas as a list of RGBA bytes (sampled every 7th pixel)."""
    return driver.execute_script(
        "const c=document.getElementById('player');"
        "const d=c.getContext('2d').getImageData(0,0,c.width,c.height).data;"
        "const out=[];for(let i=0;i<d.length;i+=28){out.push(d[i],d[i+1],d[i+2]);}return out;"
    )


def test_report_in_chromium(report: pathlib.Path, browser) -> None:  # type: ignore[no-untyped-def]
    from selenium.webdriver.common.by import By

    SHOTS.mkdir(parents=True, exist_ok=True)
    browser.get(report.as_uri())
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, f"JavaScript errors: {errors}"
    assert browser.find_element(By.ID, "toc").find_elements(By.TAG_NAME, "a"), "table of contents"

    player = browser.find_element(By.ID, "player")
    browser.execute_script("arguments[0].scrollIntoView()", player)
    first = canvas_pixels(browser)
    assert any(v < 200 for v in first), "the first frame is blank"
    browser.save_screenshot(str(SHOTS / "player-start.png"))

    # Play: frames advance and the drawing changes.
    browser.find_element(By.ID, "player-play").click()
    time.sleep(1.5)
    assert browser.execute_script("return window.springbenchPlayer.playing")
    moved = browser.execute_script("return window.springbenchPlayer.frame")
    assert moved > 0, "playing did not advance"
    playing = canvas_pixels(browser)
    assert playing != first, "the canvas did not change while playing"
    assert any(v < 200 for v in playing), "a blank frame while playing"
    browser.save_screenshot(str(SHOTS / "player-playing.png"))

    # Pause: the frame stays.
    browser.find_element(By.ID, "player-play").click()
    paused = browser.execute_script("return window.springbenchPlayer.frame")
    time.sleep(0.5)
    assert browser.execute_script("return window.springbenchPlayer.frame") == paused, "pause did not stop"

    # Scrub to the last frame: frame and picture follow.
    last = browser.execute_script("return window.springbenchPlayer.frames") - 1
    browser.execute_script(
        "const s=document.getElementById('player-scrub');s.value=arguments[0];s.dispatchEvent(new Event('input'))", last
    )
    assert browser.execute_script("return window.springbenchPlayer.frame") == last
    assert canvas_pixels(browser) != playing
    assert "diverged" in browser.find_element(By.ID, "player-ek2").text or "Ek" in browser.find_element(By.ID, "player-ek2").text

    # Sort the table by time step, both ways; filter it.
    table = browser.find_element(By.ID, "sweep-table")
    browser.execute_script("arguments[0].scrollIntoView()", table)
    header = table.find_elements(By.CSS_SELECTOR, "thead th")[2]
    assert header.text.startswith("time_step_s")

    def column(c: int) -> list[str]:
        return [r.find_elements(By.TAG_NAME, "td")[c].text for r in table.find_elements(By.CSS_SELECTOR, "tbody tr")
                if r.is_displayed()]

    header.click()
    values = [float(v) for v in column(2)]
    assert values == sorted(values) and len(set(values)) == 2, values
    header.click()
    values = [float(v) for v in column(2)]
    assert values == sorted(values, reverse=True), values
    browser.save_screenshot(str(SHOTS / "table-sorted.png"))
    box = browser.find_element(By.ID, "table-filter")
    box.send_keys("xpbd")
    assert set(column(0)) == {"xpbd"}
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, f"JavaScript errors: {errors}"
