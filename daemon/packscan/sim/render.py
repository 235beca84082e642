"""Ray-cast rendering of fringe-projection captures.

Per camera and object pose the geometry is cast once (:mod:`packscan.sim.cast`,
:class:`PixelGeometry`): for every pixel the surface point, its normal, the projector
coordinates (u, v) it sees, a shadow ray to the projector, and from those the pixel's
gain (DN per unit projected value: exposure x albedo x cos(incidence) x inverse-square
falloff x vignetting), its ambient offset and its projector blur. A pattern image is
then a cheap lookup:

    DN = offset + gain · profile(s, blur)        (s = u or v, profile pre-blurred)

followed by the camera PSF, shot + read noise, saturation and quantisation.

An :class:`~packscan.sim.imaging.ImagingModel` (default: the rig's optics alone, as
above) varies that: pixels across an edge of the geometry integrate k x k rays over
their area (:mod:`packscan.sim.supersample`), one diffuse bounce between belt and
objects adds its light (:mod:`packscan.sim.interreflect`), the projector's blur may
be a pillbox, its true gamma may differ from the one the capture declares, and the
camera PSF may carry a scatter halo.

The projector is honest about what a DMD shows: the pattern value is held constant
over each projector pixel (pixel centres at integer s), raised to the gamma, then
blurred by a Gaussian whose sigma combines the lens defocus at the point's distance
(thin lens, aperture and focus of :class:`~packscan.sim.rig.Optics`) and the camera
pixel's footprint on the projector (the box integral of the pixel, as its variance).
"""
from __future__ import annotations

import math
from dataclasses import asdict, replace
from functools import lru_cache

import cv2
import numpy as np
from scipy.ndimage import convolve1d, gaussian_filter1d

from ..capture import Capture
from ..capture.patterns import FlatPattern, Pattern, default_sequence, pattern_values
from .cast import (
    PROFILE_MARGIN_PX,
    PROFILE_RATE,
    PROFILE_START,
    SIGMA0,
    SIGMA_LEVELS,
    SIGMA_STEP,
    PixelGeometry,
    build_raycaster,
    cast_pose,
    profile_map,
)
from .imaging import ImagingModel
from .interreflect import OneBounce
from .rig import Rig
from .scene import Scene
from .supersample import EdgeSamples, sample_edges

__all__ = ["PixelGeometry", "SceneRenderer", "profile_map", "quantise", "render_capture", "render_moving_capture"]


class SceneRenderer:
    """Renders images of ``scene`` as seen by ``rig``; geometry cached per camera.

    ``image(camera_index, pattern)`` renders one frame with fresh noise each call
    (frame k of a camera uses the noise stream ``(seed, camera_index, k)``), so a run
    of calls is deterministic for a seed. ``expected(...)`` is the noise-free image.
    ``imaging`` (default: the rig's optics alone) is the imaging model.
    """

    def __init__(self, scene: Scene, rig: Rig, seed: int = 0, imaging: ImagingModel | None = None):
        self.scene = scene
        self.imaging = imaging or ImagingModel()
        self.declared_gamma = self.imaging.declared(rig.optics)
        if not self.imaging.is_default:  # same devices, the model's optics; caches shared
            rig = Rig(rig.projector, rig.cameras, self.imaging.optics(rig.optics), cache=rig.cache)
        self.rig = rig
        self.seed = int(seed)
        self._geometry: dict[int, PixelGeometry] = {}
        self._edges: dict[int, EdgeSamples] = {}
        self._bounce: dict[int, OneBounce] = {}
        self._frames: dict[int, int] = {}
        self._raycaster, self._parts, self._boxes = build_raycaster(scene)

    def geometry(self, camera_index: int) -> PixelGeometry:
        """Cast (once) and return the pixel geometry of camera ``camera_index``."""
        if camera_index not in self._geometry:
            self._geometry[camera_index] = cast_pose(self.rig, camera_index, self.scene,
                                                     self._raycaster, self._parts, self._boxes,
                                                     surface_maps=self.imaging.interreflection > 0)
        return self._geometry[camera_index]

    def edge_samples(self, camera_index: int) -> EdgeSamples | None:
        """The area-integrated edge pixels of a camera (None: one ray per pixel)."""
        if self.imaging.supersample <= 1:
            return None
        return _once(self._edges, camera_index, lambda: sample_edges(
            self.rig, camera_index, self.scene, self._raycaster, self._parts, self.geometry(camera_index),
            int(self.imaging.supersample)))

    def bounce(self, camera_index: int) -> OneBounce | None:
        """The one-bounce inter-reflection of a camera's view (None: off)."""
        if self.imaging.interreflection <= 0:
            return None
        return _once(self._bounce, camera_index, lambda: OneBounce(
            self.rig, camera_index, self.scene, self._raycaster, self._parts, self._boxes,
            self.geometry(camera_index), self.imaging.interreflection))

    # ------------------------------------------------------------------ images
    def expected(self, camera_index: int, pattern: Pattern) -> np.ndarray:
        """Noise-free camera image (H, W) float32 in DN of the 8-bit scale, after the
        camera PSF and before saturation."""
        geo = self.geometry(camera_index)
        optics = self.rig.optics
        black = _black_level(optics)
        table = None
        if isinstance(pattern, FlatPattern):
            level = 1.0 if pattern.kind == "white" else black
            image = geo.offset + geo.gain * np.float32(level)
        else:
            level = 0.0
            table = _profile_table(pattern, tuple(self.rig.projector.size),
                                   float(optics.projector_gamma), black, self.imaging.projector_psf)
            blur = geo.level_u if pattern.axis == "u" else geo.level_v
            map_x = geo.map_u if pattern.axis == "u" else geo.map_v
            value = cv2.remap(table, map_x, blur, cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
            image = geo.offset + geo.gain * value
        edges = self.edge_samples(camera_index)
        if edges is not None and len(edges.pixels):
            image.ravel()[edges.pixels] = edges.values(getattr(pattern, "axis", None), table, level)
        bounce = self.bounce(camera_index)
        if bounce is not None and len(bounce.pixels):
            image.ravel()[bounce.pixels] += bounce.light(pattern, float(optics.projector_gamma), black)
        return _camera_psf(image, optics.camera_blur_px, self.imaging.psf_halo, self.imaging.psf_halo_px)

    def image(self, camera_index: int, pattern: Pattern, frame: int | None = None) -> np.ndarray:
        """One camera frame (H, W): uint8 for 8-bit optics, else uint16 (values scaled
        to the bit depth). Shot + read noise, saturation at full scale, rounding.
        ``frame`` picks the noise stream (default: this camera's next frame number)."""
        if frame is None:
            frame = self._frames.get(camera_index, 0)
            self._frames[camera_index] = frame + 1
        return quantise(self.expected(camera_index, pattern), self.rig.optics, (self.seed, camera_index, frame),
                        self.imaging.sixteen_bit == "full")

    def images(self, camera_index: int, patterns: list[Pattern]) -> np.ndarray:
        """A stack (n, H, W) of frames, one per pattern, in order."""
        return np.stack([self.image(camera_index, p) for p in patterns])


def quantise(image: np.ndarray, optics, seed: tuple[int, ...], full_scale: bool = False) -> np.ndarray:
    """A sensor's frame of a noise-free image (H, W) float32 in DN of the 8-bit scale:
    shot noise (Gaussian, variance = signal electrons at ``optics.full_well_e`` per
    255 DN) + read noise, then saturation and rounding to ``optics.bit_depth`` bits:
    uint8, or uint16 holding the sensor's counts (0 .. 2^bits - 1), or with
    ``full_scale`` those counts scaled to 0 .. 65535. OpenCV's generator (seeded by ``seed``) is 3-4x
    faster than numpy's for the million normals a frame needs."""
    noise = np.empty(image.shape, np.float32)
    cv2.setRNGSeed(int(np.random.SeedSequence(seed).generate_state(1)[0] & 0x7FFFFFFF))
    cv2.randn(noise, 0.0, 1.0)
    sigma = np.maximum(image, 0)
    sigma *= np.float32(255.0 / optics.full_well_e)
    sigma += np.float32(optics.read_noise_dn ** 2)
    np.sqrt(sigma, out=sigma)
    noise *= sigma
    noise += image
    if optics.bit_depth == 8:
        noise += np.float32(0.5)
        np.clip(noise, 0, 255, out=noise)
        return noise.astype(np.uint8)
    return _sixteen_bit(noise, optics.bit_depth, full_scale)


def _once(store: dict, key, make):
    """``store[key]``, made by ``make()`` the first time."""
    if key not in store:
        store[key] = make()
    return store[key]


def _black_level(optics) -> float:
    return 1.0 / float(optics.projector_contrast)


def _sixteen_bit(image: np.ndarray, bits: int, full_scale: bool) -> np.ndarray:
    """A ``bits``-deep sensor's counts (from the 8-bit scale, float32) as uint16:
    rounded to its levels and, with ``full_scale``, scaled by 65535 / (2^bits - 1)
    (the PNG specification's sample-depth scaling), which is what the decoder's
    16-bit thresholds (8-bit ones x 257) expect."""
    top = (1 << bits) - 1
    levels = np.clip(np.floor(image * np.float32(top / 255.0) + np.float32(0.5)), 0, top)
    if full_scale:
        levels = np.rint(levels * np.float32(65535.0 / top))
    return levels.astype(np.uint16)


def _camera_psf(image: np.ndarray, sigma: float, halo: float, halo_sigma: float) -> np.ndarray:
    """The camera lens PSF: a Gaussian of ``sigma`` px, plus a fraction ``halo`` of
    the light in a wide Gaussian of ``halo_sigma`` px (scatter)."""
    if sigma > 0:
        image = cv2.GaussianBlur(image, (0, 0), sigma)
    if halo > 0:
        image = (1.0 - halo) * image + halo * cv2.GaussianBlur(image, (0, 0), halo_sigma)
    return image.astype(np.float32, copy=False)


def _disc_spread(sigma_samples: float) -> np.ndarray:
    """Line spread of a uniform disc whose 1-D variance is ``sigma_samples``² (radius
    2 sigma): ``sqrt(r² - x²)``, normalised, sampled at integer offsets."""
    radius = 2.0 * sigma_samples
    x = np.arange(-math.ceil(radius), math.ceil(radius) + 1, dtype=np.float64)
    # integrate the semicircle over each sample's width for small radii
    fine = x[:, None] + (np.arange(8) + 0.5)[None, :] / 8 - 0.5
    kernel = np.sqrt(np.clip(radius * radius - fine * fine, 0, None)).sum(axis=1)
    if kernel.sum() <= 0:
        kernel = (x == 0).astype(np.float64)
    return kernel / kernel.sum()


@lru_cache(maxsize=128)
def _profile_table(pattern: Pattern, projector_size: tuple[int, int], gamma: float,
                   black: float = 0.0, psf: str = "gaussian") -> np.ndarray:
    """The projected profile of ``pattern`` along its axis, blurred at each level:
    (SIGMA_LEVELS, M) float32, column i at ``s = PROFILE_START + (i + 0.5) /
    PROFILE_RATE``. Values are held over each projector pixel, raised to ``gamma``,
    lifted by the ``black`` level, 0 outside the projector frame, then blurred by a
    Gaussian or (``psf="disc"``) a defocused lens's pillbox of the level's variance."""
    extent = projector_size[0] if pattern.axis == "u" else projector_size[1]
    rate, start = PROFILE_RATE, PROFILE_START
    m = (extent + 2 * PROFILE_MARGIN_PX) * rate
    if m >= 32767:  # cv2.remap's limit on the source width
        raise ValueError(f"projector extent {extent} px is too large for the profile tables")
    s = start + (np.arange(m) + 0.5) / rate
    pixel = np.rint(s)
    values = black + (1.0 - black) * pattern_values(pattern, pixel).astype(np.float64) ** gamma
    values[(pixel < 0) | (pixel > extent - 1)] = 0.0
    table = np.empty((SIGMA_LEVELS, m), dtype=np.float32)
    for level in range(SIGMA_LEVELS):
        sigma = SIGMA0 * SIGMA_STEP ** level
        if psf == "disc":
            table[level] = convolve1d(values, _disc_spread(sigma * rate), mode="constant")
        else:
            table[level] = gaussian_filter1d(values, sigma * rate, mode="constant", truncate=4.0)
    return table


def render_capture(scene: Scene, rig: Rig, patterns: list[Pattern] | None = None,
                   seed: int = 0, calibration: Rig | None = None,
                   imaging: ImagingModel | None = None) -> Capture:
    """A complete capture of ``scene``: every camera's images for ``patterns`` (default:
    :func:`~packscan.capture.patterns.default_sequence` of the projector), the scene's truth,
    and the rig's true calibration — or ``calibration``'s devices (e.g.
    :func:`~packscan.sim.rig.perturbed_rig`: what a real calibration would report),
    through the imaging model ``imaging`` (default: the rig's optics alone)."""
    if patterns is None:
        patterns = default_sequence(rig.projector.size)
    renderer = SceneRenderer(scene, rig, seed, imaging)
    images = {cam.name: renderer.images(ci, list(patterns)) for ci, cam in enumerate(rig.cameras)}
    info = {"seed": int(seed), "scene": scene.name, "calibration": "true" if calibration is None
            else "perturbed"}
    if not renderer.imaging.is_default:
        info["imaging"] = renderer.imaging.to_json()
    return _capture(calibration or rig, list(patterns), images, scene.truth(), info,
                    optics=renderer.rig.optics, declared_gamma=renderer.declared_gamma)


def render_moving_capture(scenes: list[Scene], rig: Rig, patterns: list[Pattern] | None = None,
                          seed: int = 0, imaging: ImagingModel | None = None) -> Capture:
    """A capture whose i-th image of every camera shows ``scenes[i]`` — the part where
    the moving belt has carried it when pattern i is exposed (see
    :meth:`~packscan.sim.conveyor.Conveyor.scenes_during`). Geometry is cast once per
    frame, so it costs about one pose per image. The truth is the first frame's; the
    ``simulator`` key records how far every object moved (mm)."""
    if patterns is None:
        patterns = default_sequence(rig.projector.size)
    if len(scenes) != len(patterns):
        raise ValueError(f"moving capture: {len(scenes)} scenes for {len(patterns)} patterns")
    stacks: dict[str, list[np.ndarray]] = {cam.name: [] for cam in rig.cameras}
    for i, (scene, pattern) in enumerate(zip(scenes, patterns)):
        renderer = SceneRenderer(scene, rig, seed, imaging)
        for ci, cam in enumerate(rig.cameras):
            stacks[cam.name].append(renderer.image(ci, pattern, frame=i))
    return _capture(rig, list(patterns), {k: np.stack(v) for k, v in stacks.items()},
                    scenes[0].truth(), {"seed": int(seed), "scene": scenes[0].name,
                                        "moved_mm": _moved(scenes[0], scenes[-1])},
                    optics=renderer.rig.optics, declared_gamma=renderer.declared_gamma)


def _moved(first: Scene, last: Scene) -> list[float | None]:
    """How far each placement of ``first`` is in ``last`` (matched by conveyor part id,
    else by position in the list; None when it has left)."""
    if first.part_ids:
        where = dict(zip(last.part_ids, last.placements))
        later = [where.get(i) for i in first.part_ids]
    else:
        later = list(last.placements) + [None] * max(0, len(first.placements) - len(last.placements))
    return [None if b is None else float(np.hypot(b.x - a.x, b.y - a.y))
            for a, b in zip(first.placements, later)]


def _capture(rig: Rig, patterns: list[Pattern], images: dict, truth: dict, info: dict,
             optics=None, declared_gamma: float | None = None) -> Capture:
    """The capture of rendered ``images``: ``rig``'s devices, the projector declaring
    ``declared_gamma`` (default: the optics' gamma), the rendering ``optics`` (default:
    the rig's) recorded under ``simulator``."""
    optics = optics or rig.optics
    gamma = optics.projector_gamma if declared_gamma is None else declared_gamma
    cameras = [replace(cam, image_paths=[f"{cam.name}/{i:03d}.png" for i in range(len(patterns))])
               for cam in rig.cameras]
    if set(images) != {c.name for c in cameras}:
        raise ValueError("capture: the calibration's cameras differ from the rendering rig's")
    projector = replace(rig.projector, gamma=float(gamma))
    optics = {k: (float(v) if isinstance(v, float) else v) for k, v in asdict(optics).items()}
    return Capture(projector=projector, cameras=cameras, patterns=patterns, belt=True,
                   calibrated=True, truth=truth, images=images,
                   extra={"simulator": {**info, "optics": optics}})
