"""A local web app over a run's stored episodes: a person watches each one and scores it (Starlette + uvicorn).

Everything the page needs is served by the app itself (no CDN): it works offline.
"""

from __future__ import annotations

import functools
from pathlib import Path

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs.render import replay_gif
from torchrl_fusion.labelling.labels import LabelStore

__all__ = ["episode_gif", "make_app"]


def episode_gif(storage: TrajectoryStorage, episode_id: int, render, max_frames: int = 300) -> bytes:
    """A stored episode as an animated GIF (:func:`~torchrl_fusion.envs.render.replay_gif`)."""
    episode = storage.episodes([episode_id])[0]
    return replay_gif(episode[episode["mask"]], render, max_frames)


def make_app(storage: TrajectoryStorage, store: LabelStore, render, *, title: str, max_frames: int = 300) -> Starlette:
    """The app: ``GET /`` the page, ``GET /api/state?annotator=NAME``, ``GET /api/episodes/{id}.gif``,
    ``POST /api/labels`` (``{"annotator", "episode_id", "score"}``, ``score: null`` to skip).

    A bad request (unknown episode, score out of range or not finite, no annotator) gets a 4xx answer whose
    ``error`` names the problem, and changes nothing.
    """
    gif = functools.lru_cache(maxsize=64)(lambda episode_id: episode_gif(storage, episode_id, render, max_frames))

    def state(annotator: str) -> dict:
        done, total = store.progress(annotator) if annotator else (0, len(store.queue))
        return {
            "annotator": annotator,
            "next": store.next_episode(annotator) if annotator else None,
            "done": done,
            "total": total,
            "feedback": "binary" if store.binary else "graded",
            "range": [store.low, store.high],
            "agreement": store.agreement(),
            "title": title,
        }

    async def page(request: Request) -> HTMLResponse:
        return HTMLResponse(PAGE)

    async def get_state(request: Request) -> JSONResponse:
        return JSONResponse(state(request.query_params.get("annotator", "").strip()))

    async def get_gif(request: Request) -> Response:
        try:
            episode_id = int(request.path_params["episode_id"])
        except ValueError:
            return JSONResponse({"error": f"not an episode id: {request.path_params['episode_id']!r}"}, status_code=400)
        if episode_id not in store.queue:
            return JSONResponse({"error": f"episode {episode_id} is not in the labelling queue."}, status_code=404)
        return Response(gif(episode_id), media_type="image/gif")

    async def post_label(request: Request) -> JSONResponse:
        try:
            body = await request.json()
        except ValueError:
            return JSONResponse({"error": "the body must be JSON"}, status_code=400)
        if not isinstance(body, dict) or not {"annotator", "episode_id", "score"} <= set(body):
            return JSONResponse({"error": "expected {annotator, episode_id, score}"}, status_code=400)
        try:
            store.record(body["annotator"], body["episode_id"], body["score"])
        except KeyError as err:
            return JSONResponse({"error": str(err.args[0])}, status_code=404)
        except ValueError as err:
            return JSONResponse({"error": str(err)}, status_code=422)
        return JSONResponse(state(body["annotator"].strip()))

    routes = [
        Route("/", page),
        Route("/api/state", get_state),
        Route("/api/episodes/{episode_id}.gif", get_gif),
        Route("/api/labels", post_label, methods=["POST"]),
    ]
    return Starlette(routes=routes)


PAGE = (Path(__file__).parent / "page.html").read_text()
