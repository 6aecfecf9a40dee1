"""The designer's page in headless Chromium (Playwright), against a real server on localhost:
open a shipped problem, change a level and see the verdict change, a bad value shows the
command's message beside its field, the 3-D view draws, no console error, and the page asks
for nothing outside the server."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

pytest.importorskip("fastapi", reason="fastapi (a dependency of serve) is not installed")
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (a test extra) is not installed")

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    from htc_plan.serve.app import create_app
    from htc_plan.serve.folder import Folder
    from htc_plan.serve.server import Background

    folder = tmp_path_factory.mktemp("designer")
    for name in ("paper-verification.toml", "push-pull-banks.toml", "lateral-frazier.toml"):
        shutil.copy(PROBLEMS / name, folder / name)
    shutil.copy(PROBLEMS.parent / "benchmarks" / "profiles" / "ten-minute-sequence.toml", folder)
    with Background(create_app(Folder.of(folder))) as url:
        yield url, folder


@pytest.fixture(scope="module")
def browser():
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.skip("headless Chromium is not installed (Debian package 'chromium'; .ci/run installs it)")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=path, args=FLAGS, headless=True)
        yield b
        b.close()


def opened(browser, url):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    errors: list[str] = []
    foreign: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: foreign.append(r.url) if not r.url.startswith(url) else None)
    page.route("**/*", lambda route: route.continue_() if route.request.url.startswith(url) else route.abort())
    page.goto(url + "/")
    page.wait_for_function("Number(document.body.dataset.updates) >= 1", timeout=60_000)
    return page, errors, foreign


def updated(page, before: int) -> None:
    page.wait_for_function(f"Number(document.body.dataset.updates) > {before}", timeout=60_000)


def count(page) -> int:
    return int(page.evaluate("document.body.dataset.updates"))


@pytest.mark.slow
def test_open_edit_and_see_the_verdict_change(server, browser):
    url, _ = server
    page, errors, foreign = opened(browser, url)
    page.select_option("[data-testid=problem-list]", "paper-verification.toml")
    n = count(page)
    updated(page, n)
    verdict = page.inner_text("[data-testid=verdict]")
    assert verdict.startswith("exit 0") and "HTC-07" in verdict
    for region in ("segments", "g-chart", "joints-chart", "machine-3d", "limits"):
        assert page.locator(f"[data-testid={region}]").count() == 1, region
    # the 6 g level to 17 g: beyond the 15.96 g of the arm's top speed (and the Gz range)
    level = page.locator('[data-key="demand.gz[1].level_g"]')
    n = count(page)
    level.fill("17")
    updated(page, n)
    changed = page.inner_text("[data-testid=verdict]")
    assert changed.startswith("exit 1") and "17" in changed
    assert page.locator("[data-testid=findings] li").count() >= 1
    assert page.locator("#g-chart .scatterlayer .trace").count() >= 9  # demanded and achieved per axis, error
    assert page.locator("#machine-3d .gl-container, #machine-3d canvas").count() >= 1
    assert not errors, errors
    assert not foreign, foreign


@pytest.mark.slow
def test_a_bad_value_shows_the_commands_message_beside_its_field(server, browser):
    url, _ = server
    page, errors, _ = opened(browser, url)
    field = page.locator('[data-key="planner.cone_deg"]')
    n = count(page)
    field.fill("90")
    msg = page.locator('[data-msg="planner.cone_deg"]')
    msg.wait_for(state="visible", timeout=30_000)
    assert msg.inner_text() == "new-profile.toml: planner.cone_deg = 90: must be a number from 0 to 45 °"
    assert "invalid" in field.get_attribute("class")
    field.fill("10")
    updated(page, n)
    assert msg.inner_text() == ""
    expected = [e for e in errors if "status of 422" in e]  # the browser logs the refused plan itself
    assert len(expected) == 1 and errors == expected, errors


@pytest.mark.slow
def test_the_machine_follows_the_cursor_and_a_compare_lists_every_planner(server, browser):
    url, _ = server
    page, errors, _ = opened(browser, url)
    before = page.evaluate("JSON.stringify(document.getElementById('machine-3d').data[0].x)")
    page.locator("[data-testid=cursor]").fill("300")
    page.wait_for_function(f"JSON.stringify(document.getElementById('machine-3d').data[0].x) !== {before!r}")
    assert page.inner_text("#cursor-time") != "0.00 s"
    page.click("[data-testid=compare-button]")
    page.wait_for_selector("[data-testid=compare-rows]", timeout=60_000)
    rows = page.locator("[data-testid=compare-rows] tr").all_inner_texts()
    assert [r.split()[0] for r in rows[1:]] == ["analytic", "limited", "optimal"]
    assert not errors, errors


@pytest.mark.slow
def test_a_long_profile_shows_the_solvers_progress(server, browser):
    """The ten-minute sequence (a ~1 s solve, longer on a loaded machine): while it is planned,
    the status line names the solver's iteration; then the page updates."""
    url, _ = server
    page, errors, _ = opened(browser, url)
    n = count(page)
    page.select_option("[data-testid=problem-list]", "ten-minute-sequence.toml")
    page.wait_for_function("(document.getElementById('status').textContent || '').includes('solver iteration')",
                           timeout=60_000, polling=50)
    assert int(page.get_attribute("[data-testid=status]", "data-iteration")) >= 0
    updated(page, n)
    assert page.inner_text("[data-testid=status]").startswith("planned in")
    assert not errors, errors


@pytest.mark.slow
def test_a_weaker_pitch_drive_beside_the_machine_a_against_b(server, browser):
    """A against B: the opened profile (the verification profile) on HTC-07 and on HTC-07 with
    its pitch acceleration lowered to 4 rad/s²: two rows, B's largest |G| error above A's (a
    weaker pitch drive tracks the onsets worse: benchmarks/RESULTS.md's what-if study), and the
    difference said in words."""
    url, _ = server
    page, errors, _ = opened(browser, url)
    n = count(page)
    page.select_option("[data-testid=problem-list]", "paper-verification.toml")
    updated(page, n)
    page.fill("#limit-b", "pitch.acceleration=4")
    page.click("[data-testid=ab-button]")
    page.wait_for_selector("[data-testid=ab-rows]", timeout=60_000)
    rows = page.locator("[data-testid=ab-rows] tr").all_inner_texts()
    assert len(rows) == 3 and rows[1].startswith("A") and "pitch.acceleration=4" in rows[2]
    a_err, b_err = (float(r.split("\t")[1]) for r in rows[1:])
    assert b_err > a_err
    said = page.inner_text("#compare-table")
    assert "B − A: max |G| error +" in said
    assert not errors, errors
