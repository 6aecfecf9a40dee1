"""`htc-plan serve`: the designer's application on uvicorn, until Ctrl-C."""

from __future__ import annotations

import secrets
import sys
import threading
import webbrowser
from pathlib import Path

from .app import LOCAL, create_app
from .folder import Folder
from .jobs import Jobs


def warm_up(folder: Folder, jobs: Jobs) -> None:
    """Plan a small problem once, in its turn like any edit, so that the first edit does not pay
    for the solver's set-up."""
    from ..model.problem import load_problem

    text = ('name = "warm-up"\n[demand]\nstart_g = [0.0, 0.0, 1.4]\n[[demand.gz]]\nlevel_g = 2.0\n'
            'onset_g_per_s = 1.0\nhold_s = 1.0\n')
    try:
        jobs.plan(None, load_problem(folder.root / "warm-up.toml", text))
    except Exception:  # noqa: BLE001 - a warm-up that fails costs the first edit its time, nothing more
        pass


def serve(folder: str | Path | None, host: str = "127.0.0.1", port: int = 8765, open_page: bool = False,
          printer=print) -> int:  # noqa: ANN001
    """Serve folder at host:port; a host other than localhost gets a token. Returns the exit code."""
    import uvicorn

    where = Folder.of(folder)
    token = None if host in LOCAL else secrets.token_urlsafe(18)
    app = create_app(where, host, token)
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{port}/" + (f"?token={token}" if token else "")
    printer(f"htc-plan serve: {where.root}\n  open {url}\n  the HTTP API: http://{shown}:{port}/docs\n"
            "  Ctrl-C stops it")
    threading.Thread(target=warm_up, args=(where, app.state.jobs), daemon=True).start()
    if open_page:
        threading.Timer(1.0, webbrowser.open, args=(url,)).start()
    config = uvicorn.Config(app, host=host, port=port, log_level="warning", access_log=False)
    server = uvicorn.Server(config)
    try:
        server.run()
    except KeyboardInterrupt:
        pass
    if not server.started:
        print(f"htc-plan: could not serve on {host}:{port} (is the port in use?)", file=sys.stderr)
        return 2
    return 0


class Background:
    """The application served on localhost from a thread (for a notebook, a test or a benchmark):

        with Background(create_app(Folder.of("problems"))) as url:
            httpx.post(url + "/api/plan", content=text)
    """

    def __init__(self, app, port: int = 0) -> None:  # noqa: ANN001
        import socket

        import uvicorn

        if port == 0:
            with socket.socket() as s:
                s.bind(("127.0.0.1", 0))
                port = s.getsockname()[1]
        self.url = f"http://127.0.0.1:{port}"
        self.server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self) -> str:
        import time

        self.thread.start()
        for _ in range(400):
            if self.server.started:
                return self.url
            time.sleep(0.025)
        raise RuntimeError(f"the server at {self.url} did not start")

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(10)
