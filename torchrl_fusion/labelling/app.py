"""A local web app over a run's stored episodes: a person watches each one and scores it, or watches two side by side
and says which is closer to the wish (Starlette + uvicorn).

Everything the page needs is served by the app itself (no CDN): it works offline.

It is a web service on the annotator's machine, so it defends what a browser lets other sites do to one:

- **Host allow-list** (Starlette's ``TrustedHostMiddleware``): a request whose ``Host`` is not one the server was
  started for (a DNS-rebinding page, ``Host: evil.example``) gets a 400 and sees nothing.
- **Writes only from the page**: ``POST /api/labels`` needs ``Content-Type: application/json``, the per-server token
  the page carries (``X-Labelling-Token``), and an ``Origin``, when the browser sends one, equal to the server's own.
  A page of another origin can neither send such a request without a CORS preflight (which is not answered) nor read
  the token.
- **Nothing the page shows is parsed as HTML**, and a strict Content-Security-Policy (scripts and styles from the app's
  own files only) stops an injected script from running even if it were.
- **Bounded requests**: a body over 4 KiB gets a 413, nesting or numbers Python cannot hold a 400 or 422 — every bad
  request a 4xx whose ``error`` names the problem, never a 500.
"""

from __future__ import annotations

import functools
import json
import secrets
from pathlib import Path

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs.render import png_frame, replay_frames, replay_gif
from torchrl_fusion.labelling.labels import LabelsDamaged, LabelStore

__all__ = ["LOCAL_HOSTS", "MAX_BODY_BYTES", "TOKEN_HEADER", "episode_frames", "episode_gif", "make_app"]

LOCAL_HOSTS = ("127.0.0.1", "localhost")
"""The ``Host`` names a server bound to the loopback interface answers to."""

MAX_BODY_BYTES = 4096
"""The largest ``POST /api/labels`` body (a label is under 200 bytes)."""

TOKEN_HEADER = "X-Labelling-Token"

SECURITY_HEADERS = {
    "Content-Security-Policy": (
        "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; connect-src 'self'; "
        "base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
    ),
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}

_STATIC = Path(__file__).parent


def episode_gif(storage: TrajectoryStorage, episode_id: int, render, max_frames: int = 300) -> bytes:
    """A stored episode as an animated GIF (:func:`~torchrl_fusion.envs.render.replay_gif`)."""
    episode = storage.episodes([episode_id])[0]
    return replay_gif(episode[episode["mask"]], render, max_frames)


def episode_frames(storage: TrajectoryStorage, episode_id: int, render, max_frames: int = 300):
    """A stored episode's frames and the step each shows (:func:`~torchrl_fusion.envs.render.replay_frames`)."""
    episode = storage.episodes([episode_id])[0]
    return replay_frames(episode[episode["mask"]], render, max_frames)


def _legend(render) -> list[dict]:
    """The renderer's ``legend`` as ``[{"label", "colour": "#rrggbb"}]`` (empty without one)."""
    return [
        {"label": str(label), "colour": "#" + "".join(f"{int(c):02x}" for c in colour)}
        for label, colour in getattr(render, "legend", ())
    ]


class _SecurityHeaders:
    """ASGI middleware: :data:`SECURITY_HEADERS` on every response."""

    def __init__(self, app) -> None:
        self.app = app
        self.headers = [(k.lower().encode(), v.encode()) for k, v in SECURITY_HEADERS.items()]

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), *self.headers]}
            await send(message)

        await self.app(scope, receive, send_with_headers)


def _error(message: str, status: int) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


async def _bounded_body(request: Request) -> bytes | None:
    """The body, or ``None`` once it passes :data:`MAX_BODY_BYTES` (read no further)."""
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > MAX_BODY_BYTES:
        return None
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_BODY_BYTES:
            return None
    return body


def make_app(
    storage: TrajectoryStorage,
    store: LabelStore,
    render,
    *,
    title: str,
    max_frames: int = 300,
    allowed_hosts=LOCAL_HOSTS,
    token: str | None = None,
    next_command: str | None = None,
    wish: str | None = None,
    order=None,
) -> Starlette:
    """The app: ``GET /`` the page (and its ``/page.js``, ``/page.css``), ``GET /api/state?annotator=NAME``,
    ``GET /api/episodes/{id}.gif``, ``GET /api/episodes/{id}/frames`` (``{"frames", "steps", "fps"}``: what the page's
    player pauses, steps and speeds through) and ``GET /api/episodes/{id}/frames/{i}.png``, ``POST /api/labels`` (``{"annotator", "episode_id", "score"}``, ``score: null``
    to skip; a second score of an episode revises the first; in pairwise mode ``{"annotator", "pair": [first, second],
    "preference"}`` with 1, 0.5 or 0), ``POST /api/labels/undo`` (``{"annotator"}``: the annotator's latest answer
    withdrawn, its episode or pair queued again); writes are JSON with the page's token in ``X-Labelling-Token``.

    A bad request (unknown episode, score out of range or not finite, no annotator, no token, another origin, too
    large) gets a 4xx answer whose ``error`` names the problem, and changes nothing.

    Args:
        storage (TrajectoryStorage): the stored episodes (read only).
        store (LabelStore): where the scores go (a pairwise store's queue holds pairs: the page shows two replays).
        render: steps → ``[T, H, W, 3]`` uint8 frames (the registration's).

    Keyword Args:
        title (str): the page's heading.
        max_frames (int, optional): longer episodes are shown every k-th step. Defaults to 300.
        allowed_hosts (sequence of str, optional): the ``Host`` names served (without the port). Defaults to
            :data:`LOCAL_HOSTS`.
        token (str, optional): the write token the page carries. Defaults to a fresh random one per app.
        next_command (str, optional): what to run once the queue is labelled (shown on the finished page).
        wish (str, optional): the wish being scored, in words (shown above the replay).
        order (ActiveOrder, optional): reorders the queue as scores arrive (``label.order=active``); without it the
            queue keeps the intent stage's draw order.
    """
    token = token if token is not None else secrets.token_urlsafe(24)
    gif = functools.lru_cache(maxsize=64)(lambda episode_id: episode_gif(storage, episode_id, render, max_frames))
    frames_of = functools.lru_cache(maxsize=8)(
        lambda episode_id: episode_frames(storage, episode_id, render, max_frames)
    )
    png = functools.lru_cache(maxsize=1024)(lambda episode_id, index: png_frame(frames_of(episode_id)[0][index]))
    legend = _legend(render)
    page_html = (_STATIC / "page.html").read_text().replace("{{TOKEN}}", token)

    def state(annotator: str) -> dict:
        done, total = store.progress(annotator) if annotator else (0, len(store.queue))
        item = store.next_item(annotator) if annotator else None
        return {
            "annotator": annotator,
            "next": list(item) if store.pairwise and item is not None else item,  # an episode id, or [first, second]
            "done": done,
            "total": total,
            "skipped": store.skipped(annotator) if annotator else 0,
            "feedback": "pairwise" if store.pairwise else "binary" if store.binary else "graded",
            "range": [store.low, store.high],
            "agreement": store.agreement(),
            "title": title,
            "wish": wish,
            "legend": legend,
            "next_command": next_command,
            "order": order.status() if order is not None else {"order": "draw"},
        }

    async def page(request: Request) -> HTMLResponse:
        return HTMLResponse(page_html)

    async def script(request: Request) -> Response:
        return Response((_STATIC / "page.js").read_text(), media_type="text/javascript")

    async def style(request: Request) -> Response:
        return Response((_STATIC / "page.css").read_text(), media_type="text/css")

    async def get_state(request: Request) -> JSONResponse:
        annotator = request.query_params.get("annotator", "").strip()
        if len(annotator) > 64:
            return _error("the annotator must be a name of 1 to 64 characters.", 422)
        try:
            return JSONResponse(state(annotator))
        except LabelsDamaged as err:
            return _error(str(err), 503)

    def _queued(text: str):
        """The queued episode ``text`` names, or the error answer."""
        if not (text.isdigit() and len(text) <= 18):
            return _error(f"not an episode id: {text[:40]!r}", 400)
        episode_id = int(text)
        if episode_id not in store.episode_ids:
            return _error(f"episode {episode_id} is not in the labelling queue.", 404)
        return episode_id

    async def get_gif(request: Request) -> Response:
        episode_id = _queued(request.path_params["episode_id"])
        if isinstance(episode_id, Response):
            return episode_id
        return Response(gif(episode_id), media_type="image/gif")

    async def get_frames(request: Request) -> Response:
        episode_id = _queued(request.path_params["episode_id"])
        if isinstance(episode_id, Response):
            return episode_id
        steps = frames_of(episode_id)[1]
        return JSONResponse({"frames": steps.numel(), "steps": steps.tolist(), "fps": 8})

    async def get_frame(request: Request) -> Response:
        episode_id = _queued(request.path_params["episode_id"])
        if isinstance(episode_id, Response):
            return episode_id
        text, count = request.path_params["index"], frames_of(episode_id)[1].numel()
        if not (text.isdigit() and int(text) < count):
            return _error(f"episode {episode_id} has frames 0 to {count - 1}, not {text[:40]!r}.", 404)
        return Response(png(episode_id, int(text)), media_type="image/png")

    async def _write_request(request: Request, required: set):
        """The JSON body of a write from the labelling page itself, or the error answer that refuses it."""
        if request.headers.get("content-type", "").split(";")[0].strip().lower() != "application/json":
            return _error("labels are posted as JSON (Content-Type: application/json).", 415)
        origin = request.headers.get("origin")
        if origin is not None and origin != f"{request.url.scheme}://{request.headers.get('host', '')}":
            return _error(f"a label may only be posted from the labelling page itself, not from {origin[:80]!r}.", 403)
        if not secrets.compare_digest(request.headers.get(TOKEN_HEADER, ""), token):
            return _error(f"the request lacks the page's write token ({TOKEN_HEADER}); reload the page.", 403)
        raw = await _bounded_body(request)
        if raw is None:
            return _error(f"the body is larger than {MAX_BODY_BYTES} bytes.", 413)
        try:
            body = json.loads(raw)
        except (ValueError, RecursionError) as err:  # malformed, too deeply nested, or an integer too long to read
            return _error(f"the body must be a JSON object: {str(err)[:120]}", 400)
        if not isinstance(body, dict) or not required <= set(body):
            return _error(f"expected {{{', '.join(sorted(required))}}}", 400)
        return body

    async def post_label(request: Request) -> JSONResponse:
        item, answer = ("pair", "preference") if store.pairwise else ("episode_id", "score")
        body = await _write_request(request, {"annotator", item, answer})
        if isinstance(body, JSONResponse):
            return body
        try:
            store.record(body["annotator"], body[item], body[answer])
            if order is not None:
                order.notify()
        except KeyError as err:
            return _error(str(err.args[0]), 404)
        except LabelsDamaged as err:
            return _error(str(err), 503)
        except ValueError as err:
            return _error(str(err), 422)
        return JSONResponse(state(body["annotator"].strip()))

    async def post_undo(request: Request) -> JSONResponse:
        body = await _write_request(request, {"annotator"})
        if isinstance(body, JSONResponse):
            return body
        try:
            store.undo(body["annotator"])
            if order is not None:
                order.notify()
        except LabelsDamaged as err:
            return _error(str(err), 503)
        except ValueError as err:
            return _error(str(err), 422)
        return JSONResponse(state(body["annotator"].strip()))

    routes = [
        Route("/", page),
        Route("/page.js", script),
        Route("/page.css", style),
        Route("/api/state", get_state),
        Route("/api/episodes/{episode_id}.gif", get_gif),
        Route("/api/episodes/{episode_id}/frames", get_frames),
        Route("/api/episodes/{episode_id}/frames/{index}.png", get_frame),
        Route("/api/labels", post_label, methods=["POST"]),
        Route("/api/labels/undo", post_undo, methods=["POST"]),
    ]
    middleware = [Middleware(_SecurityHeaders), Middleware(TrustedHostMiddleware, allowed_hosts=list(allowed_hosts))]
    return Starlette(routes=routes, middleware=middleware)
