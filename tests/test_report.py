"""Figures and the HTML report: the PNGs read at a glance, and report.html renders in a real
browser (headless Chromium) with every image and the limits table."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from matplotlib.figure import Figure

from htc_plan.checks.verify import verify
from htc_plan.output.plots import compare_figure, plan_figures
from htc_plan.planners.analytic import plan_analytic

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def test_figures_are_figures(verification_problem):
    plan = plan_analytic(verification_problem)
    figs = plan_figures(plan, verify(plan, verification_problem.machine), verification_problem.machine)
    assert set(figs) == {"g", "arm", "gimbal", "body", "timeline"}
    assert all(isinstance(f, Figure) for f in figs.values())
    # violations are marked on the gimbal figure (the analytic plan breaks the pitch limit)
    labels = [line.get_label() for ax in figs["gimbal"].axes for line in ax.get_lines()]
    assert "violated" in labels
    assert isinstance(compare_figure({"a": plan, "b": plan}), Figure)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    demand = out / "demand.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1.4\n2,0,0,1.4\n3,0,0,4\n6,0,0,4\n")
    res = subprocess.run([sys.executable, "-m", "htc_plan.cli", "report", str(demand), "--compare", "--out",
                          str(out / "r")], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    return out / "r"


def test_report_files(report):
    for name in ("g", "arm", "gimbal", "body", "timeline", "compare"):
        assert (report / f"{name}.png").stat().st_size > 10_000
    html = (report / "report.html").read_text()
    assert "http://" not in html and "https://" not in html  # self-contained
    assert html.count("data:image/png;base64,") == 6 and "id='limits'" in html and "id='compare'" in html
    assert json.loads((report / "summary.json").read_text())["method"] == "optimal"


def test_plan_plot_writes_the_pngs(tmp_path):
    demand = tmp_path / "d.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,2\n3,0,0,2\n")
    res = subprocess.run([sys.executable, "-m", "htc_plan.cli", "plan", str(demand), "--method", "analytic",
                          "--plot", "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    pngs = sorted(p.name for p in (tmp_path / "o").glob("*.png"))
    assert pngs == ["arm.png", "body.png", "g.png", "gimbal.png", "timeline.png"]


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_report_renders_in_chromium(report, tmp_path):
    browser_path = chromium()
    if browser_path is None:
        pytest.skip("headless Chromium is not installed (Debian package 'chromium'; .ci/run installs it)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (a test extra) is not installed")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=browser_path, args=CHROMIUM_FLAGS[1:],
                                     headless=True)
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.goto((report / "report.html").as_uri())
        page.wait_for_load_state("load")
        sizes = page.eval_on_selector_all("img", "imgs => imgs.map(i => [i.complete, i.naturalWidth, i.naturalHeight])")
        rows = page.eval_on_selector_all("#limits tr", "rows => rows.length")
        page.screenshot(path=str(tmp_path / "report.png"), full_page=True)
        browser.close()
    assert len(sizes) == 6 and all(done and w > 0 and h > 0 for done, w, h in sizes)
    assert rows > 10  # header + one row a limit
    assert (tmp_path / "report.png").stat().st_size > 10_000
