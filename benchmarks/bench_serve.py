"""htc-plan serve, measured: edit-to-updated-page latency in headless Chromium, the server's part
of it (parse, plan, verify, serialise), a load test (8 users x 50 edits) and the page's weight.

    python benchmarks/bench_serve.py [--edits 15] [--runs 7] [--users 8]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import platform
import shutil
import statistics
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

from htc_plan.checks.verify import verify
from htc_plan.planning import solve
from htc_plan.serve.app import create_app
from htc_plan.serve.folder import Folder
from htc_plan.serve.payload import encoded
from htc_plan.serve.server import Background

ROOT = Path(__file__).resolve().parent.parent
CASES = {"paper-verification": ROOT / "problems" / "paper-verification.toml",
         "lateral-frazier (multi-axis)": ROOT / "problems" / "lateral-frazier.toml",
         "ten-minute-sequence": ROOT / "benchmarks" / "profiles" / "ten-minute-sequence.toml"}


def quantiles(xs: list[float]) -> tuple[float, float, float]:
    q = statistics.quantiles(xs, n=100) if len(xs) > 1 else [xs[0]] * 99
    return statistics.median(xs), q[94], q[98]


def server_part(folder: Folder, path: Path, runs: int) -> dict[str, float]:
    """Medians (s) of parsing the TOML, planning (the optimal planner, its verification included),
    verifying again alone (what verification costs of it) and serialising the answer."""
    text = path.read_text()
    parts: dict[str, list[float]] = {"parse": [], "plan": [], "of it verify": [], "serialise": [], "bytes": []}
    for _ in range(runs + 1):
        t0 = time.perf_counter()
        problem = folder.problem(text, path.name)
        t1 = time.perf_counter()
        result = solve(problem)
        t2 = time.perf_counter()
        verify(result.plan, problem.machine)
        t3 = time.perf_counter()
        body = encoded(result, "x")
        t4 = time.perf_counter()
        for k, v in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, len(body)), strict=True):
            parts[k].append(v)
    return {k: statistics.median(v[1:]) for k, v in parts.items()}  # the first run warms the caches


def browser_latency(url: str, file: str, edits: int) -> tuple[list[float], int, int]:
    """Edit a level edits times; each time, ms from the keystroke to the page updated."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=shutil.which("chromium"), args=["--no-sandbox"], headless=True)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        got = {"bytes": 0}
        page.on("response", lambda r: got.__setitem__("bytes", got["bytes"] + int(r.headers.get("content-length",
                                                                                                   "0") or 0)))
        page.goto(url + "/")
        page.wait_for_function("Number(document.body.dataset.updates) >= 1", timeout=120_000)
        first = got["bytes"]
        page.select_option("[data-testid=problem-list]", file)
        page.wait_for_function("Number(document.body.dataset.updates) >= 2", timeout=120_000)
        key = page.evaluate("[...document.querySelectorAll('[data-key$=\"level_g\"]')].map(e => e.dataset.key)"
                            ".filter(k => k.includes('[1]'))[0]")
        field = page.locator(f'[data-key="{key}"]')
        base = float(field.input_value())
        out = []
        for e in range(edits):
            n = int(page.evaluate("document.body.dataset.updates"))
            field.fill(f"{base + 0.1 * (1 + e % 5):.2f}")
            page.wait_for_function(f"Number(document.body.dataset.updates) > {n}", timeout=120_000)
            out.append(float(page.evaluate("document.body.dataset.latencyMs")) / 1000)
        per_update = int(page.evaluate("document.body.dataset.bytes"))
        browser.close()
    return out, first, per_update


def load(url: str, users: int) -> tuple[float, list[float], list[int]]:
    """The load test's users (tests/test_serve_load.py: 50 edits each, every fifth followed at
    once by the next, so that the first is abandoned) against url; wall time, latencies, statuses."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_serve_load import user

    latencies: list[float] = []
    statuses: list[int] = []

    async def everyone() -> None:
        await asyncio.gather(*(user(url, k, latencies, statuses) for k in range(users)))

    start = time.perf_counter()
    asyncio.run(everyone())
    return time.perf_counter() - start, latencies, statuses


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--edits", type=int, default=15)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--users", type=int, default=8)
    args = ap.parse_args()
    print(f"{date.today()} · {platform.machine()} · {platform.processor() or platform.system()} · python "
          f"{platform.python_version()}\n")
    with tempfile.TemporaryDirectory() as tmp:
        for path in CASES.values():
            shutil.copy(path, tmp)
        folder = Folder.of(tmp)
        print("| problem | parse s | plan s (verify included) | of it verify s | serialise s | answer kB |")
        print("|---|---|---|---|---|---|")
        for label, path in CASES.items():
            p = server_part(folder, path, args.runs)
            print(f"| {label} | {p['parse']:.4f} | {p['plan']:.3f} | {p['of it verify']:.3f} | {p['serialise']:.4f} "
                  f"| {p['bytes'] / 1000:.0f} |")
        app = create_app(folder)
        with Background(app) as url:
            print("\n| problem (browser, edit to updated page, debounce 150 ms included) | p50 s | p95 s | "
                  "first load kB | per update kB |")
            print("|---|---|---|---|---|")
            for label, path in CASES.items():
                lat, first, update = browser_latency(url, path.name, args.edits)
                p50, p95, _ = quantiles(lat)
                print(f"| {label} | {p50:.3f} | {p95:.3f} | {first / 1000:.0f} | {update / 1000:.0f} |", flush=True)
            before = json.loads(json.dumps(app.state.jobs.counts.__dict__))
            wall, lat, statuses = load(url, args.users)
            after = app.state.jobs.counts
        p50, p95, p99 = quantiles(lat)
        failed = sum(s not in (200, 409) for s in statuses)
        print(f"\nload: {args.users} users x 50 edits = {len(statuses)} requests in {wall:.1f} s, "
              f"{len(statuses) / wall:.1f} requests/s; latency p50 {p50:.3f} s, p95 {p95:.3f} s, p99 {p99:.3f} s; "
              f"cancelled {after.cancelled - before['cancelled']}; failed {failed}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
