"""The live profile designer's web application (FastAPI): the page, and an HTTP API that plans a
problem TOML, checks it, and lists and saves what the folder holds. Its OpenAPI schema is at
/docs. Safe to leave running: only the hosts it serves as are answered (no DNS rebinding), a
token is required where it was started with one, request bodies and profiles are capped, paths
stay inside the folder, and an error is a JSON answer with the command's one-line message."""

from __future__ import annotations

import hmac
import json
import re
import tomllib
from dataclasses import asdict, replace
from importlib import resources
from pathlib import Path
from typing import Annotated

from fastapi import FastAPI, Query, Request
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles

from ..checks.diagnose import diagnose
from ..model.errors import ProblemError
from ..model.machine import machine_data, machine_toml
from ..model.problem import PLANNERS, Problem
from ..model.settings import form
from ..model.variants import machine_variant, parse_assignment
from ..output.files import jsonable
from ..output.verdict import demand_verdict
from ..planners.base import Cancelled
from .folder import Exists, Folder, Refused
from .jobs import KEPT, Jobs
from .payload import encoded

MAX_BODY = 256 * 1024  # bytes of a request body (a problem TOML is a few kB)
MAX_SAMPLES = 250_000  # samples of a profile (duration × output rate): 20 min at 200 Hz
LOCAL = ("127.0.0.1", "localhost", "::1")
WILDCARDS = ("0.0.0.0", "::")  # bind addresses meaning every interface
METHODS = [str(m) for m in PLANNERS]
STATIC = Path(str(resources.files("htc_plan") / "serve" / "static"))


def _error(status: int, message: str, **detail: object) -> JSONResponse:
    return JSONResponse({"error": message, **detail}, status_code=status)


def _problem_error(exc: ProblemError) -> JSONResponse:
    return _error(422, exc.line(), file=exc.file, key=exc.key, value=str(exc.value), rule=exc.rule)


def _bare_host(header: str) -> str:
    """The host of a Host header without its port: "[::1]:8765" -> "::1", "localhost:80" -> "localhost"."""
    if header.startswith("["):
        return header[1:].split("]")[0]
    return header.rsplit(":", 1)[0] if header.count(":") == 1 else header


def naming_machine(text: str, machine_file: str) -> str:
    """A problem TOML's text with its top-level `machine` set to machine_file (the line replaced,
    or put first where there is none)."""
    lines = text.splitlines()
    top = next((i for i, line in enumerate(lines) if line.lstrip().startswith("[")), len(lines))
    line = f"machine = {json.dumps(machine_file)}"
    for i in range(top):
        if re.match(r"\s*machine\s*=", lines[i]):
            lines[i] = line
            break
    else:
        lines.insert(0, line)
    return "\n".join(lines) + "\n"


def _plotly_js() -> Path:
    import plotly

    return Path(plotly.__file__).parent / "package_data" / "plotly.min.js"


def create_app(folder: Folder, host: str = "127.0.0.1", token: str | None = None) -> FastAPI:
    """The application for folder, answering as host (and localhost); token: required of every
    request (cookie htc_token, header Authorization: Bearer, or ?token=) where given."""
    app = FastAPI(title="htc-plan serve", description=__doc__, version="1")
    jobs = Jobs()
    app.state.jobs, app.state.folder = jobs, folder
    variants: dict[str, dict[str, object]] = {}  # plan id -> its machine_variant, while the plan is kept
    hosts = {h.strip("[]").lower() for h in (*LOCAL, host)}
    # bound to every interface, the server is reached by names it cannot know (its addresses on
    # each network): there the token, which a rebinding page does not have, is what guards it
    any_host = host.strip("[]") in WILDCARDS and token is not None

    @app.middleware("http")
    async def guard(request: Request, call_next):  # noqa: ANN001, ANN202
        name = (request.headers.get("host") or "").lower()
        if not any_host and _bare_host(name) not in hosts:
            known = ", ".join(sorted(hosts))
            return _error(403, f"the Host header {name!r} is not one this server answers as ({known})")
        if token is not None:
            given = (request.cookies.get("htc_token") or request.query_params.get("token")
                     or request.headers.get("authorization", "").removeprefix("Bearer ").strip())
            if not hmac.compare_digest((given or "").encode(), token.encode()):
                return _error(403, "this server needs its token (printed when it started): open the URL with ?token=")
        size = request.headers.get("content-length")
        if size is not None and size.isdigit() and int(size) > MAX_BODY:
            return _error(413, f"the request body is {int(size)} bytes; the cap is {MAX_BODY} bytes")
        response = await call_next(request)
        if token is not None and request.query_params.get("token") == token:
            response.set_cookie("htc_token", token, httponly=True, samesite="strict")
        return response

    async def text_of(request: Request) -> str:
        raw = await request.body()
        if len(raw) > MAX_BODY:
            raise _Capped(f"the request body is {len(raw)} bytes; the cap is {MAX_BODY} bytes")
        return raw.decode("utf-8", errors="replace")

    def problem_of(text: str, name: str, limits: list[str]) -> Problem:
        problem = folder.problem(text, name or "edited.toml")
        samples = problem.demand.duration_s * problem.rate_hz
        if samples > MAX_SAMPLES:
            raise ProblemError(name or "edited.toml", "demand", f"{samples:.0f} samples",
                               f"a profile here is at most {MAX_SAMPLES} samples (duration × rate_hz); "
                               "plan a longer one with htc-plan plan")
        if limits:
            pairs = [parse_assignment(t, "machine_limit") for t in limits]
            problem = replace(problem, machine=machine_variant(problem.machine, [(k, v[0]) for k, v in pairs],
                                                               "machine_limit"))
        return problem

    class _Capped(Exception):
        pass

    @app.exception_handler(_Capped)
    async def capped(request: Request, exc: _Capped) -> JSONResponse:
        return _error(413, str(exc))

    @app.exception_handler(ProblemError)
    async def bad_problem(request: Request, exc: ProblemError) -> JSONResponse:
        return _problem_error(exc)

    @app.exception_handler(Refused)
    async def refused(request: Request, exc: Refused) -> JSONResponse:
        return _error(403, str(exc))

    @app.exception_handler(Exists)
    async def exists(request: Request, exc: Exists) -> JSONResponse:
        return _error(409, f"{exc}; save again with overwrite to replace it")

    @app.exception_handler(Exception)
    async def fault(request: Request, exc: Exception) -> JSONResponse:
        from ..planners.base import fault_text

        return _error(500, f"the server could not answer: {fault_text(exc)}")

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def page() -> HTMLResponse:
        return HTMLResponse((STATIC / "index.html").read_text(encoding="utf-8"))

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly_js() -> FileResponse:
        return FileResponse(_plotly_js(), media_type="text/javascript")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/api/problems", summary="The problem files of the folder")
    def problems() -> list[dict[str, str]]:
        return folder.problems()

    @app.get("/api/problems/{name}", summary="One problem file: its text and its contents as JSON")
    def problem(name: str) -> JSONResponse:
        try:
            text = folder.read(name)
        except FileNotFoundError:
            return _error(404, f"{name}: no such problem in the folder")
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            return _error(422, f"{name}: TOML syntax error: {exc}")
        return JSONResponse({"file": folder.inside(name, ".toml").name, "text": text, "doc": doc})

    @app.get("/api/machines", summary="HTC-07 and the machine files of the folder")
    def machines() -> list[dict[str, str]]:
        return folder.machines()

    @app.get("/api/settings", summary="Every planner setting: type, unit, range, default, rule")
    def settings(rate_hz: float = 200.0) -> list[dict[str, object]]:
        return form(rate_hz if rate_hz > 0 else 200.0)

    @app.post("/api/plan", summary="Plan a problem TOML (the body, as text)",
              description="Returns summary.json's keys, samples for display and links to the plan's files; "
                          "422 with the command's one-line message for a bad problem; 409 when the same client "
                          "sent a newer edit before this one was planned.")
    async def plan(request: Request, method: str | None = None,
                   client: str | None = None, name: str = "edited.toml",
                   machine_limit: Annotated[list[str] | None, Query()] = None) -> JSONResponse:
        from starlette.concurrency import run_in_threadpool

        machine_limit = machine_limit or []
        if method is not None and method not in METHODS:
            raise ProblemError("request", "method", method, f"must be one of {', '.join(METHODS)}")
        problem_ = problem_of(await text_of(request), name, machine_limit)
        try:
            plan_id, result = await run_in_threadpool(jobs.plan, client, problem_, method)
        except Cancelled as exc:
            return _error(409, f"abandoned: {exc}", cancelled=True)
        variant = {k: v[0] for k, v in (parse_assignment(t, "machine_limit") for t in machine_limit)}
        if variant:  # summary.json's machine_variant, for the plan's files
            variants[plan_id] = {"machine_variant": variant}
            for gone in [k for k in variants if jobs.result(k) is None]:
                del variants[gone]
        return Response(encoded(result, plan_id, {"machine_variant": variant} if variant else None),
                        media_type="application/json")

    @app.post("/api/check", summary="What in a problem's demand no motion can produce (the body: TOML)")
    async def check(request: Request, name: str = "edited.toml") -> JSONResponse:
        problem_ = problem_of(await text_of(request), name, [])
        findings = diagnose(problem_)
        return JSONResponse(jsonable({"exit_code": 1 if findings else 0, "feasible": not findings,
                                      "findings": [f.as_dict() for f in findings],
                                      "verdict": demand_verdict(findings, problem_.machine)}))

    @app.get("/api/plans/{plan_id}/{file}", summary="A planned result's plan.csv, summary.json or report.html")
    def plan_file(plan_id: str, file: str) -> Response:
        result = jobs.result(plan_id)
        if result is None:
            return _error(404, f"no plan {plan_id!r} here (plans are kept for the last {KEPT} edits)")
        if file == "plan.csv":
            from ..model.plan import extra_columns

            parts = result.plan.csv_parts(extra_columns(result.plan, result.problem.machine))
            return Response(b"".join(parts), media_type="text/csv")
        if file == "summary.json":
            info = result.summary(**variants.get(plan_id, {}))
            return Response(json.dumps(jsonable(info), indent=2, allow_nan=False) + "\n",
                            media_type="application/json")
        if file == "report.html":
            from ..output.bundle import report_files

            info = jsonable(result.summary())
            _, html = report_files(info, result.plan, result.verification, result.problem.machine)
            return HTMLResponse(html)
        return _error(404, f"{file!r}: a plan has plan.csv, summary.json and report.html")

    @app.post("/api/save", summary="Save a problem TOML, and the files of a plan, into the folder",
              description="Body JSON: name, toml, plan_id (optional), overwrite (default false). "
                          "409 where a file is there and overwrite is false.")
    async def save(request: Request) -> JSONResponse:
        try:
            data = json.loads(await text_of(request))
            name, text = str(data["name"]), str(data["toml"])
        except (ValueError, KeyError, TypeError):
            return _error(422, "the body must be JSON with name and toml")
        overwrite = bool(data.get("overwrite", False))
        limits = [str(t) for t in data.get("machine_limit") or []]
        stem = name.removesuffix(".toml")
        planned = problem_of(text, f"{stem}.toml", limits)  # a problem that loads, or 422 naming what is wrong
        plan_id = data.get("plan_id")
        result = jobs.result(str(plan_id)) if plan_id else None
        if plan_id and result is None:
            return _error(404, f"no plan {plan_id!r} here to save")
        out = folder.inside(stem)
        machine_file = folder.inside(f"{stem}.machine", ".toml") if limits else None
        if not overwrite:  # everything checked before anything is written
            for there in [folder.inside(stem, ".toml"), *([out / "plan.csv"] if result else []),
                          *([machine_file] if machine_file else [])]:
                if there.exists():
                    raise Exists(f"{there.relative_to(folder.root)} is there already")
        written = []
        if machine_file is not None:  # the changed limits as a machine file the problem names
            written.append(folder.save(machine_file.name, machine_toml(planned.machine), overwrite))
            text = naming_machine(text, machine_file.name)
            if machine_data(folder.problem(text, f"{stem}.toml").machine) != machine_data(planned.machine):
                raise RuntimeError("the saved machine file does not read back as the machine planned on")
        written.append(folder.save(stem, text, overwrite, ".toml"))
        if result is not None:
            from ..output.bundle import report_files
            from ..output.files import write_outputs

            out.mkdir(exist_ok=True)
            info = result.summary(**variants.get(str(plan_id), {}))
            write_outputs(out, result.plan, info, True, result.problem.machine)
            _, html = report_files(jsonable(info), result.plan, result.verification, result.problem.machine)
            (out / "report.html").write_text(html, encoding="utf-8")
            written += [out / "plan.csv", out / "summary.json", out / "report.html"]
        return JSONResponse({"saved": [str(p.relative_to(folder.root)) for p in written]})

    @app.get("/api/progress", summary="A client's edit in the planner: waiting, or the solver's iteration")
    def progress(client: str) -> dict[str, object]:
        now = jobs.progress(client)
        return {"planning": now is not None, **(now.as_dict() if now is not None else {})}

    @app.get("/api/status", summary="What the server has planned since it started")
    def status() -> dict[str, object]:
        return {"folder": folder.root.name, **asdict(jobs.counts)}

    return app
