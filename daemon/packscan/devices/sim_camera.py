"""The simulated camera: renders a frame for each trigger pulse, like a triggered OAK.

It depends only on a renderer callable ``renderer(camera_index, pattern) -> ndarray``
(``packscan.sim.SceneRenderer(scene, rig, seed).image``); the simulated line sets a new
renderer per part with :meth:`SimCamera.set_renderer`. :meth:`SimCamera.trigger` is the
FSIN edge: it queues the pattern the projector displays (from
:meth:`.sim_projector.SimDLPC350.trigger`), a worker thread renders it off the caller's
thread, and :meth:`grab` returns the frames with the camera's sequence numbers, its
device clock (µs, its own epoch) and the host arrival time, as the OAK driver does.
"""
from __future__ import annotations

import queue
import random
import threading
from typing import Callable, Sequence

import numpy as np

from ..capture.patterns import FlatPattern, Pattern
from .camera import Camera, CameraError, Frame, host_time_us

Renderer = Callable[[int, Pattern], np.ndarray]
BLACK = FlatPattern("black")


class SimCamera(Camera):
    """``camera_index`` is what the renderer gets; ``seed`` fixes the start of the
    sequence counter and the device-clock epoch; ``drop_rate`` (0..1) loses frames on
    purpose, so the matching and timeouts get exercised."""

    def __init__(self, name: str, camera_index: int, renderer: Renderer | None = None,
                 seed: int = 0, drop_rate: float = 0.0, queue_size: int = 256):
        super().__init__(name, reconnect_attempts=1, reconnect_backoff_s=0.0)
        self.camera_index = camera_index
        self.renderer = renderer
        self.drop_rate = drop_rate
        self._rng = random.Random(seed)
        self._sequence = self._rng.randrange(0, 1 << 16)
        self._epoch_us = host_time_us() - self._rng.randrange(10**6, 10**9)
        self._requests: queue.Queue = queue.Queue()
        self._frames: queue.Queue = queue.Queue(maxsize=queue_size)
        self._worker: threading.Thread | None = None
        self.exposure_us = 0
        self.errors: list[str] = []

    def set_renderer(self, renderer: Renderer) -> None:
        """The renderer for the frames triggered from now on (one per part)."""
        self._requests.put(("renderer", renderer))

    def trigger(self, pattern: Pattern | None, host_us: int | None = None) -> None:
        """One exposure pulse while ``pattern`` is displayed (None: nothing displayed,
        the frame is the black scene). ``host_us`` is the pulse time on the host clock
        (default: now)."""
        t = host_time_us() if host_us is None else host_us
        self._requests.put(("frame", pattern if pattern is not None else BLACK, t))

    def _open(self) -> None:
        if self._worker is None or not self._worker.is_alive():
            self._worker = threading.Thread(target=self._render_loop, daemon=True,
                                            name=f"sim-camera-{self.name}")
            self._worker.start()

    def _close(self) -> None:
        if self._worker is not None:
            self._requests.put(("stop",))
            self._worker.join(timeout=5.0)
            self._worker = None

    def _configure(self, n_frames: int, exposure_us: int) -> None:
        self.exposure_us = exposure_us

    def _flush(self) -> int:
        dropped = 0
        while True:
            try:
                self._frames.get_nowait()
                dropped += 1
            except queue.Empty:
                return dropped

    def _grab(self, n: int, timeout_s: float) -> list[Frame]:
        out: list[Frame] = []
        deadline = host_time_us() + int(timeout_s * 1e6)
        while len(out) < n:
            left = (deadline - host_time_us()) / 1e6
            if left <= 0:
                break
            try:
                out.append(self._frames.get(timeout=left))
            except queue.Empty:
                break
        return out

    def _render_loop(self) -> None:
        renderer = self.renderer
        while True:
            request = self._requests.get()
            if request[0] == "stop":
                return
            if request[0] == "renderer":
                renderer = request[1]
                continue
            _, pattern, t_host = request
            self._sequence += 1
            if self.drop_rate and self._rng.random() < self.drop_rate:
                continue
            if renderer is None:
                self.errors.append("frame triggered before a renderer was set")
                continue
            try:
                image = np.asarray(renderer(self.camera_index, pattern))
            except Exception as err:  # a renderer fault must not kill the camera thread
                self.errors.append(f"renderer failed: {' '.join(str(err).split())}")
                continue
            frame = Frame(self.name, self._sequence, t_host - self._epoch_us,
                          host_time_us(), image)
            try:
                self._frames.put_nowait(frame)
            except queue.Full:
                self.errors.append("frame queue full: frame dropped")

    def grab(self, n: int, timeout_s: float) -> list[Frame]:
        frames = super().grab(n, timeout_s)
        if self.errors:
            errors, self.errors = self.errors, []
            raise CameraError(f"camera {self.name}: {errors[0]}"
                              + (f" (+{len(errors) - 1} more)" if len(errors) > 1 else ""))
        return frames

    def device_time_us(self, host_us: int) -> int:
        """The camera's device clock at host time ``host_us`` (for tests and the sim
        trigger board, which stamps pulses on the host clock)."""
        return host_us - self._epoch_us


def fan_out(projector_trigger: Callable[[], object], cameras: Sequence[SimCamera]
            ) -> Callable[[int | None], object]:
    """One callable for the simulated line's FRAME events: advance the simulated
    projector one pattern, then expose every camera on what it displays. Returns the
    projector's :class:`~.sim_projector.DisplayedPattern` (or None).

    Pass ``host_us`` derived from the board's FRAME timestamp (``start_us`` plus one
    fixed board-to-host offset) rather than the time the event was read: then the
    frames' timestamps carry no event-loop jitter and :func:`.camera.match_frames`
    lines them up exactly."""
    def pulse(host_us: int | None = None):
        shown = projector_trigger()
        pattern = getattr(shown, "pattern", None) if shown is not None else None
        for cam in cameras:
            cam.trigger(pattern, host_us)
        return shown
    return pulse
