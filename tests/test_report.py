"""Figures and the HTML report: the PNGs read at a glance, and report.html renders in a real
browser (headless Chromium) with every image and the limits table."""

import json
import re
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from htc_plan.checks.verify import verify
from htc_plan.output.htmlpage import figure_alt
from htc_plan.output.interactive import MAX_POINTS, thin
from htc_plan.output.plots import compare_figure, g_figure, gimbal_figure, plan_figures, timeline_figure
from htc_plan.output.plotstyle import CLIP, ERROR_MIN_G, G_MIN_SPAN, excursions, fmt, spans, view
from htc_plan.planners.analytic import plan_analytic
from htc_plan.planners.limited import plan_limited

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def test_figures_are_figures(verification_problem):
    plan = plan_analytic(verification_problem)
    machine = verification_problem.machine
    figs = plan_figures(plan, verify(plan, machine), machine)
    assert set(figs) == {"g", "arm", "gimbal", "body", "timeline"}
    assert all(isinstance(f, Figure) for f in figs.values())
    # the analytic plan breaks the pitch acceleration limit: shaded and named in the legend
    assert any(t.startswith("violated: pitch.acceleration") for t in _legend(figs["gimbal"]))
    assert isinstance(compare_figure({"a": plan, "b": plan}, machine), Figure)


@pytest.mark.slow
def test_legends_cover_no_data(verification_problem):
    """Every legend lies beside its panel (or below the figure's), never over a plot."""
    machine = verification_problem.machine
    plan = plan_analytic(verification_problem)
    figs = {**plan_figures(plan, verify(plan, machine), machine), "compare": compare_figure({"a": plan}, machine)}
    for name, fig in figs.items():
        FigureCanvasAgg(fig).draw()  # lays the figure out as savefig does
        boxes = [ax.get_window_extent() for ax in fig.axes]
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + fig.legends
        assert legends, name
        for legend in legends:
            lb = legend.get_window_extent()
            assert not any(lb.overlaps(b) for b in boxes), name


def _legend(fig: Figure) -> list[str]:
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def _rippled(plan, amplitude=0.02):
    """The plan with a small ripple on its achieved Gx: what good tracking looks like."""
    g = plan.g.copy()
    g[:, 0] += amplitude * np.sin(2 * np.pi * plan.t)
    return replace(plan, g=g)


def test_g_figure_error_panel_and_minimum_spans(verification_problem):
    machine = verification_problem.machine
    plan = _rippled(plan_analytic(verification_problem))
    fig = g_figure(plan, machine)
    gx, gy, gz, mag, err = fig.axes[:5]
    lo, hi = err.get_ylim()
    assert lo == pytest.approx(-hi) and hi >= ERROR_MIN_G  # symmetric, at least ±0.05 g
    assert hi < 2 * ERROR_MIN_G  # and not wider than the largest error needs
    assert np.ptp(gx.get_ylim()) >= G_MIN_SPAN and np.ptp(gy.get_ylim()) >= G_MIN_SPAN  # ripple stays small
    gx_error = next(line for line in err.get_lines() if line.get_label().startswith("Gx"))
    assert np.abs(gx_error.get_ydata()).max() == pytest.approx(0.02, rel=1e-3)
    assert "max 0.02 g" in gx_error.get_label()
    legend = _legend(fig)
    assert "range ±10 g (off scale)" in legend and "|G| ≥ 1 g" in legend and "demanded" in legend
    big = g_figure(_rippled(plan, 0.3), machine).axes[4].get_ylim()[1]  # a larger error widens the scale
    assert big > 0.3


def test_limits_stay_readable_beside_a_thousandfold_excursion(verification_problem):
    machine = verification_problem.machine
    plan = plan_analytic(verification_problem)
    pitch = gimbal_figure(plan, machine, verify(plan, machine)).axes[5]  # pitch acceleration
    limit = machine.pitch.max_acceleration
    lo, hi = pitch.get_ylim()
    assert lo < -limit and hi > limit and hi < 1.2 * CLIP * limit  # the limit in view, the view cut
    peak = plan.column("theta_dd")[np.argmax(np.abs(plan.column("theta_dd")))]
    assert abs(peak) > 100 * limit
    texts = [t.get_text() for t in pitch.get_legend().get_texts()]
    assert f"limit ±{limit:g} rad/s²" in texts
    assert any(t.startswith(f"off scale: up to {fmt(peak)} rad/s²") for t in texts), texts


def test_compare_figure_has_joints_and_the_demand_on_top(verification_problem):
    machine = verification_problem.machine
    analytic = plan_analytic(verification_problem)
    fig = compare_figure({"analytic": analytic, "limited": plan_limited(verification_problem)}, machine)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert {"arm speed ψ̇ (rad/s)", "arm acceleration ψ̈ (rad/s²)", "roll acceleration φ̈ (rad/s²)",
            "pitch acceleration θ̈ (rad/s²)", "Gz (g)"} <= set(labels)
    gz = fig.axes[labels.index("Gz (g)")]
    demand = max(gz.get_lines(), key=lambda line: line.get_zorder())
    assert np.allclose(demand.get_ydata(), analytic.g_ref[:, 2])  # drawn last: visible over the analytic curve


def test_timeline_draws_the_shortest_violation_visibly(verification_problem):
    plan = plan_analytic(verification_problem)
    v = verify(plan, verification_problem.machine)
    shortest = min(b - a for c in v.checks for a, b in c.windows)
    fig = timeline_figure(plan, v)
    widths = [np.ptp(path.vertices[:, 0]) for coll in fig.axes[0].collections for path in coll.get_paths()]
    span = plan.t[-1] - plan.t[0]
    assert shortest < span / 1000 and min(widths) >= span / 250 * (1 - 1e-9)


def test_view_rules():
    x = np.array([0.0, 0.01, -0.01])
    v = view(x, -10, 10, keep_limits=False, min_span=1.0, clip=None)
    assert v.hi - v.lo >= 1.0 and v.hi < 10  # a far range limit is not drawn in, the span is kept
    v = view(np.array([0.0, 6.0]), -10, 10, keep_limits=False, clip=None)
    assert v.hi > 10  # the data reach NEAR of the limit: it comes into view
    v = view(np.array([-6000.0, 2.0]), -8, 8)
    assert -1.2 * CLIP * 8 < v.lo < -CLIP * 8 and v.clipped  # cut a little beyond CLIP × the limit
    assert excursions(np.arange(5.0), np.array([0, 50, 60, 0, -40.0]), v) == [(2.0, 60.0), (4.0, -40.0)]
    assert view(np.array([0.001]), symmetric=True, min_span=0.1).hi >= 0.05
    assert spans(((1.0, 1.0),), 0.0, 100.0, 1 / 200) == [(0.75, 0.5)]
    assert spans(((0.0, 0.0), (100.0, 100.0)), 0.0, 100.0, 1 / 200) == [(0.0, 0.5), (99.5, 0.5)]  # inside


def test_thin_keeps_every_sample_within_its_tolerance():
    t = np.linspace(0.0, 60.0, 12_001)
    x = np.clip((t - 20) * 3, 0, 4.6) + 1.4 + 0.05 * np.sin(40 * t) * ((t > 21) & (t < 24))
    tol = 1e-3
    idx = thin(t, x, tol)
    assert idx[0] == 0 and idx[-1] == len(t) - 1
    assert np.abs(np.interp(t, t[idx], x[idx]) - x).max() <= tol
    assert len(idx) < 1500  # the holds collapse
    noise = np.random.default_rng(1).normal(size=120_000)
    assert len(thin(np.arange(120_000.0), noise, 1e-9)) == MAX_POINTS  # a bounded page for any plan


def test_alt_texts_say_what_the_figure_shows(report):
    html = (report / "report.html").read_text()
    alts = re.findall(r"alt='([^']*)'", html)
    assert len(alts) == 6 and all(len(a) > 60 for a in alts)
    info = json.loads((report / "summary.json").read_text())
    e = max(info["tracking"].values(), key=lambda e: e["max"])
    assert f"{e['max']:.4g} g" in figure_alt("g", info)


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
    # self-contained: no script, image or style from elsewhere (plotly.js is inlined, once; its code
    # names the SVG namespace URLs, which load nothing; the browser test counts the requests)
    outside = re.sub(r"<script[^>]*>.*?</script>", "", html, flags=re.S)
    assert "http://" not in outside and "https://" not in outside
    assert not re.search(r"<(script|img|link|iframe)[^>]+(src|href)=['\"]?(https?:)?//", html)
    assert html.count("Plotly.newPlot") == 4 and html.count("plotly.js v") == 1  # g, joints, timeline, compare
    assert outside.count("data:image/png;base64,") == 6 and "id='limits'" in html and "id='compare'" in html
    assert json.loads((report / "summary.json").read_text())["method"] == "optimal"


@pytest.mark.slow
def test_plan_plot_writes_the_pngs(tmp_path):
    demand = tmp_path / "d.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,2\n3,0,0,2\n")
    res = subprocess.run([sys.executable, "-m", "htc_plan.cli", "plan", str(demand), "--method", "analytic",
                          "--plot", "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    pngs = sorted(p.name for p in (tmp_path / "o").glob("*.png"))
    assert pngs == ["arm.png", "body.png", "g.png", "gimbal.png", "timeline.png"]


@pytest.mark.slow
def test_compare_plot_writes_compare_png(tmp_path):
    demand = tmp_path / "d.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1.4\n1,0,0,1.4\n2,0,0,3\n4,0,0,3\n")
    res = subprocess.run([sys.executable, "-m", "htc_plan.cli", "compare", str(demand), "--plot", "--quiet",
                          "--out", str(tmp_path / "c")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "c" / "compare.png").stat().st_size > 10_000
    res = subprocess.run([sys.executable, "-m", "htc_plan.cli", "compare", str(demand), "--plot"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "--plot" in res.stderr


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.slow
def test_report_renders_in_chromium(report, tmp_path):
    """In headless Chromium: every image loads, the interactive figures draw, a hover label
    appears over a trace, the page asks for nothing outside its own file, and print shows the PNGs
    in place of the interactive figures."""
    browser_path = chromium()
    if browser_path is None:
        pytest.skip("headless Chromium is not installed (Debian package 'chromium'; .ci/run installs it)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (a test extra) is not installed")
    page_uri = (report / "report.html").as_uri()
    requests: list[str] = []
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=browser_path, args=CHROMIUM_FLAGS[1:],
                                     headless=True)
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.on("request", lambda r: requests.append(r.url))
        page.route("**/*", lambda route: route.continue_() if route.request.url == page_uri else route.abort())
        page.goto(page_uri)
        page.wait_for_load_state("load")
        sizes = page.eval_on_selector_all("img", "imgs => imgs.map(i => [i.complete, i.naturalWidth, i.naturalHeight])")
        rows = page.eval_on_selector_all("#limits tr", "rows => rows.length")
        page.wait_for_selector("#plot-g .main-svg")
        plots = page.eval_on_selector_all(".js-plotly-plot", "ps => ps.map(p => p.querySelectorAll('.scatterlayer "
                                          ".trace').length)")
        # hover over the middle of the G figure's first panel: plotly draws its hover label
        drag = page.locator("#plot-g .nsewdrag").first  # the Gx panel's
        drag.scroll_into_view_if_needed()
        box = drag.bounding_box()
        for f in (0.40, 0.45):
            page.mouse.move(box["x"] + box["width"] * f, box["y"] + box["height"] * 0.5)
        page.wait_for_selector("#plot-g .hoverlayer .hovertext, #plot-g .hoverlayer .legend", timeout=5000)
        hover = page.eval_on_selector("#plot-g .hoverlayer", "e => e.textContent")
        page.screenshot(path=str(tmp_path / "report.png"), full_page=True)
        page.emulate_media(media="print")
        shown = page.eval_on_selector_all(
            "figure", "fs => fs.map(f => [f.className, getComputedStyle(f).display !== 'none'])")
        browser.close()
    assert len(sizes) == 6 and all(done and w > 0 and h > 0 for done, w, h in sizes)
    assert rows > 10  # header + one row a limit
    assert len(plots) == 4 and all(n >= 1 for n in plots) and plots[0] >= 12  # g (12 lines), joints, timeline, compare
    assert "achieved" in hover and "demanded" in hover
    assert requests == [page_uri]  # nothing outside the file: no script, font or image fetched
    assert all(visible == cls.startswith("png") for cls, visible in shown)  # print: the PNGs only
    assert (tmp_path / "report.png").stat().st_size > 10_000
