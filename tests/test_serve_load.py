"""A bounded load test on localhost: 8 simulated users, 50 edits each, on a real server; some
edits follow the last before its answer (the stale one is abandoned, 409). No request fails,
and every user's last edit is planned. Latency is measured here and in benchmarks/bench_serve.py."""

from __future__ import annotations

import asyncio
import shutil
import statistics
import time
from pathlib import Path

import pytest

pytest.importorskip("fastapi", reason="fastapi (a dependency of serve) is not installed")
httpx = pytest.importorskip("httpx")

USERS, EDITS = 8, 50
PROBLEM = """name = "load"
[demand]
start_g = [0.0, 0.0, 1.4]
[[demand.gz]]
level_g = 1.4
hold_s = 1.0
[[demand.gz]]
level_g = {level:.2f}
onset_g_per_s = 2.0
hold_s = 2.0
[[demand.gx]]
level_g = {side:.2f}
onset_g_per_s = 1.0
hold_s = 2.0
"""


async def user(url: str, k: int, latencies: list[float], statuses: list[int]) -> int:
    async with httpx.AsyncClient(base_url=url, timeout=120) as c:
        last = 0
        pending: list[asyncio.Task] = []
        for e in range(EDITS):
            body = PROBLEM.format(level=2.0 + 0.1 * ((k + e) % 30), side=0.05 * (e % 7))

            async def send(body: str = body) -> int:
                start = time.perf_counter()
                r = await c.post(f"/api/plan?client=user{k}", content=body)
                latencies.append(time.perf_counter() - start)
                statuses.append(r.status_code)
                return r.status_code

            task = asyncio.create_task(send())
            if e % 5 == 4:  # a quick second edit: the first is abandoned (or already done)
                pending.append(task)
                await asyncio.sleep(0.01)
                continue
            last = await task
        await asyncio.gather(*pending)
        return last


@pytest.mark.slow
def test_eight_users_fifty_edits_each(tmp_path):
    from htc_plan.serve.app import create_app
    from htc_plan.serve.folder import Folder
    from htc_plan.serve.server import Background

    shutil.copy(Path(__file__).resolve().parent.parent / "problems" / "paper-verification.toml", tmp_path)
    app = create_app(Folder.of(tmp_path))
    latencies: list[float] = []
    statuses: list[int] = []

    async def everyone(url: str) -> list[int]:
        return await asyncio.gather(*(user(url, k, latencies, statuses) for k in range(USERS)))

    with Background(app) as url:
        start = time.perf_counter()
        lasts = asyncio.run(asyncio.wait_for(everyone(url), timeout=600))
        wall = time.perf_counter() - start
    assert len(statuses) == USERS * EDITS
    assert set(statuses) <= {200, 409}, sorted(set(statuses))  # 409: an edit its user replaced
    assert lasts == [200] * USERS  # every user's last edit is planned
    counts = app.state.jobs.counts
    assert counts.planned + counts.cancelled == USERS * EDITS and counts.iterations_after_cancel <= counts.cancelled
    q = statistics.quantiles(latencies, n=100)
    print(f"\n{USERS * EDITS} requests in {wall:.1f} s ({USERS * EDITS / wall:.1f}/s); latency p50 {q[49]:.3f} s, "
          f"p95 {q[94]:.3f} s, p99 {q[98]:.3f} s; cancelled {counts.cancelled}")
