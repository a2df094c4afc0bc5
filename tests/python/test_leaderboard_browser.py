"""leaderboard.html of `springbench suite --quick` in headless Chromium (the browser
setup of test_report_browser.py): no JavaScript errors, one table per scene, sorting by
a click on a header, and a screenshot. The screenshot goes to
target/report-screenshots/leaderboard.png; with SPRINGBENCH_UPDATE_SCREENSHOTS=1 also to
docs/leaderboard.png (the README's picture):

    SPRINGBENCH_UPDATE_SCREENSHOTS=1 .venv/bin/python -m pytest tests/python/test_leaderboard_browser.py -q
"""

import os
import pathlib
import shutil
import subprocess

import pytest
from test_report_browser import SHOTS, browser  # noqa: F401  (the shared Chromium fixture)

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def leaderboard(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("suite")
    subprocess.run(["cargo", "run", "--release", "-q", "--", "suite", "--quick", "--out", str(out)],
                   cwd=REPO, check=True, capture_output=True)
    return out / "leaderboard.html"


def test_leaderboard_in_chromium(leaderboard: pathlib.Path, browser) -> None:  # type: ignore[no-untyped-def]  # noqa: F811
    from selenium.webdriver.common.by import By

    SHOTS.mkdir(parents=True, exist_ok=True)
    browser.get(leaderboard.as_uri())
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, f"JavaScript errors: {errors}"
    assert "springbench" in browser.find_element(By.ID, "machine").text
    tables = browser.find_elements(By.CSS_SELECTOR, "table.sortable")
    assert len(tables) == 4, "one table per scene of the quick suite"

    # Sort the first table by its static-error column (3rd): numbers ascending, – last.
    table = tables[0]
    head = table.find_elements(By.TAG_NAME, "th")[2]
    head.click()
    assert head.get_attribute("aria-sort") == "ascending"
    cells = [r.find_elements(By.TAG_NAME, "td")[2].text for r in table.find_elements(By.CSS_SELECTOR, "tbody tr")]
    numbers = [float(c) for c in cells if c != "–"]
    assert numbers == sorted(numbers) and numbers, cells
    assert all(c == "–" for c in cells[len(numbers):]), "undefined cells after the numbers"
    head.click()
    assert head.get_attribute("aria-sort") == "descending"
    head.click()  # back to ascending for the picture

    browser.set_window_size(1400, 1000)
    shot = SHOTS / "leaderboard.png"
    browser.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000, "a screenshot with content"
    if os.environ.get("SPRINGBENCH_UPDATE_SCREENSHOTS") == "1":
        shutil.copyfile(shot, REPO / "docs" / "leaderboard.png")
