"""The simulated world's rendering, in a process of its own.

On a real station the light falls on the sensor for free; on the simulated line the
ray casting that stands for it is heavy (a geometry cast per part pose, then one cheap
look-up per pattern). It runs here, in one ``spawn``-ed process, so that it never
competes with the daemon's event loop for the interpreter lock: the daemon's process
does what it would do on a real station, and the rendering cost is reported apart.

:meth:`SimWorld.prepare` casts a part's geometry as soon as the part is known (when it
enters the belt, ahead of the station); :meth:`SimWorld.renderer` gives the simulated
cameras a ``renderer(camera_index, pattern) -> image`` that blocks until the image of
that part is rendered.
"""
from __future__ import annotations

import logging
import multiprocessing
import time
from collections import OrderedDict
from concurrent.futures import Future, ProcessPoolExecutor

log = logging.getLogger("packscan.sim.world")

# ---------------------------------------------------------------- in the world process
_RIG = None
_RENDERERS: "OrderedDict[int, object]" = OrderedDict()
WORLD_KEEPS = 8  # parts whose geometry the world keeps (the newest)


def _world_init(rig_section: dict) -> None:
    global _RIG
    from . import rig_from_config

    _RIG = rig_from_config(rig_section)


def _world_prepare(key: int, scene, seed: int) -> float:
    """Cast every camera's geometry of one part; returns the seconds it took."""
    from . import SceneRenderer

    start = time.perf_counter()
    renderer = SceneRenderer(scene, _RIG, seed)
    for ci in range(len(_RIG.cameras)):
        renderer.geometry(ci)
    _RENDERERS[key] = renderer
    while len(_RENDERERS) > WORLD_KEEPS:
        _RENDERERS.popitem(last=False)
    return time.perf_counter() - start


def _world_image(key: int, camera_index: int, pattern):
    renderer = _RENDERERS.get(key)
    if renderer is None:
        raise KeyError(f"simulated part {key} was not prepared (or was forgotten)")
    return renderer.image(camera_index, pattern)


def _world_warm_up() -> float:
    """Render an empty belt once, so the first part does not pay for imports and caches."""
    from ..capture.patterns import FlatPattern
    from . import Scene

    seconds = _world_prepare(-1, Scene("belt"), 0)
    _world_image(-1, 0, FlatPattern("white"))
    _RENDERERS.pop(-1, None)
    return seconds


# ---------------------------------------------------------------- in the daemon
class SimWorld:
    def __init__(self, rig_section: dict, render_timeout_s: float = 30.0):
        self.rig_section = rig_section
        self.render_timeout_s = render_timeout_s
        self._executor: ProcessPoolExecutor | None = None
        self._prepared: dict[int, Future] = {}
        self.prepare_seconds: list[float] = []

    def start(self) -> None:
        self._executor = ProcessPoolExecutor(
            1, mp_context=multiprocessing.get_context("spawn"), initializer=_world_init,
            initargs=(self.rig_section,))
        self._executor.submit(_world_warm_up).result(timeout=300)

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
            for process in list((getattr(self._executor, "_processes", None) or {}).values()):
                process.terminate()
            self._executor = None

    def prepare(self, key: int, scene, seed: int) -> Future:
        """Start casting part ``key``'s geometry (returns at once)."""
        future = self._executor.submit(_world_prepare, key, scene, seed)
        future.add_done_callback(self._note_time)
        self._prepared[key] = future
        while len(self._prepared) > WORLD_KEEPS:
            self._prepared.pop(next(iter(self._prepared)))
        return future

    def _note_time(self, future: Future) -> None:
        if not future.cancelled() and future.exception() is None:
            self.prepare_seconds.append(future.result())

    def renderer(self, key: int):
        """``renderer(camera_index, pattern) -> image`` of part ``key`` (blocking; for
        the simulated cameras' render threads)."""
        def render(camera_index: int, pattern):
            prepared = self._prepared.get(key)
            if prepared is not None:
                prepared.result(timeout=self.render_timeout_s)
            return self._executor.submit(_world_image, key, camera_index, pattern).result(
                timeout=self.render_timeout_s)
        return render
