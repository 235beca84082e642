"""Captures rendered by Mitsuba 3, a physically based path tracer, as an independent check.

The project's own simulator (``packscan.sim``) and its measurement were written by
the same team; where an edge falls depends on how blur, mixed pixels and
inter-reflections are modelled. Mitsuba models them its own way: a ``projector``
emitter (a pinhole projecting a texture, here the pattern held over each projector
pixel), a path tracer with inter-reflections (``max_depth`` 4: direct light and two
diffuse bounces), a perspective sensor whose pixels integrate ``spp`` stratified
rays over their area (box filter). The scene is the simulator's: the belt plane
(albedo 0.6, without its faint weave), every product's mesh (subdivided so that its
printed label, one albedo per triangle from the same label texture, is resolved to
``texel_mm``), Lambertian everywhere.

What this module adds after Mitsuba: a Gaussian camera PSF (``psf_px``), the
projector's black level (1/1000 of white), and the simulator's sensor noise and
quantisation (:func:`packscan.sim.render.quantise`); a pre-blur of the projected
texture (``projector_blur_px``, at 4 x 4 texels per projector pixel) stands in for a projector lens, whose blur Mitsuba's pinhole projector lacks.

Mitsuba's camera frame is x left, y up, z forward; OpenCV's (the contract's) is x
right, y down: the sensor's ``to_world`` is therefore ``R.T @ diag(-1, -1, 1)``
at the device centre. Its image plane runs from pixel edge 0 to W, so the contract's
principal point ``(W - 1) / 2`` (pixel centres) is Mitsuba's centred one;
:func:`check_conventions` in ``bench_mitsuba`` measures both on rendered images.
Needs PyPI ``mitsuba`` (``make bench-mitsuba`` installs it); the ``llvm_ad_rgb``
variant runs where an LLVM of version 17 or later is installed, else ``scalar_rgb``.
"""
from __future__ import annotations

import math
import os
import re
import subprocess
from dataclasses import dataclass, replace
from typing import Callable

import cv2
import numpy as np

from packscan.capture import Capture
from packscan.capture.patterns import Pattern, pattern_image
from packscan.sim import Optics, Rig, Scene
from packscan.sim.render import quantise

TEXELS_PER_PIXEL = 4
MIN_LLVM = 17  # older LLVMs cannot select the fminimum that Dr.Jit emits


@dataclass(frozen=True)
class MitsubaSettings:
    """``spp`` stratified samples per pixel (a square number); ``max_depth`` path
    length (2: direct light only); ``texel_mm`` the longest triangle edge of the
    label meshes; ``psf_px`` camera PSF sigma; ``projector_blur_px`` projector blur
    sigma (projector px); ``gamma`` the projector's response (declared 1 in the
    capture); ``optics`` the sensor noise, exposure and bit depth."""

    spp: int = 16
    max_depth: int = 4
    texel_mm: float = 1.0
    psf_px: float = 0.5
    projector_blur_px: float = 0.5
    gamma: float = 1.0
    optics: Optics = Optics()


def _llvm_library() -> str | None:
    """The newest libLLVM (version >= MIN_LLVM) the dynamic linker knows, or None."""
    try:
        listing = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True, check=False).stdout
    except OSError:
        return None
    found = []
    for line in listing.splitlines():
        match = re.search(r"libLLVM[-.]?(\d+)[^ ]*\.so[^ ]* .*=> (\S+)", line) or \
            re.search(r"libLLVM\.so\.(\d+)[^ ]* .*=> (\S+)", line)
        if match and int(match.group(1)) >= MIN_LLVM:
            found.append((int(match.group(1)), match.group(2)))
    return max(found)[1] if found else None


def load_mitsuba():
    """Import Mitsuba with the fastest CPU variant this machine runs (raises
    ImportError when it is not installed)."""
    library = os.environ.get("DRJIT_LIBLLVM_PATH") or _llvm_library()
    if library:
        os.environ["DRJIT_LIBLLVM_PATH"] = library
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb" if library and "llvm_ad_rgb" in mi.variants() else "scalar_rgb")
    return mi


def device_to_world(mi, device):
    """Mitsuba ``to_world`` of a contract device (see the module doc)."""
    R, t = np.asarray(device.R, float), np.asarray(device.t, float)
    matrix = np.eye(4)
    matrix[:3, :3] = R.T @ np.diag([-1.0, -1.0, 1.0])
    matrix[:3, 3] = -R.T @ t
    return mi.ScalarTransform4f(matrix.tolist())


def _fov_deg(device) -> float:
    K = np.asarray(device.K, float)
    if abs(K[0, 0] - K[1, 1]) > 1e-6 * K[0, 0] or abs(K[0, 1]) > 1e-9:
        raise ValueError("mitsuba: devices need square pixels without skew")
    if np.any(np.asarray(device.dist if device.dist is not None else [0.0], float)):
        raise ValueError("mitsuba: devices need a lens without distortion")
    return math.degrees(2.0 * math.atan(device.size[0] / (2.0 * K[0, 0])))


def _principal_offset(device) -> tuple[float, float]:
    """Mitsuba's principal point offsets (fractions of the image size) of ``K``."""
    K = np.asarray(device.K, float)
    w, h = device.size
    return (K[0, 2] - (w - 1) / 2.0) / w, (K[1, 2] - (h - 1) / 2.0) / h


def subdivide(vertices: np.ndarray, triangles: np.ndarray, normals: np.ndarray | None,
              max_edge: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Split triangles at the middle of their longest edge until every edge is at
    most ``max_edge``: ``(corners (n, 3, 3), corner normals (n, 3, 3) or None)``,
    winding kept."""
    tri = vertices[triangles]
    nrm = None if normals is None else normals[triangles]
    while True:
        edges = np.stack([np.linalg.norm(tri[:, (k + 1) % 3] - tri[:, (k + 2) % 3], axis=1) for k in range(3)], 1)
        split = edges.max(axis=1) > max_edge
        if not split.any():
            return tri, nrm
        k = edges[split].argmax(axis=1)
        rows = np.arange(split.sum())

        def halves(corners, unit):
            a, b, c = (corners[split][rows, (k + j) % 3] for j in range(3))
            m = (b + c) / 2.0
            if unit:
                m /= np.linalg.norm(m, axis=1, keepdims=True)
            return np.concatenate([corners[~split], np.stack([a, b, m], 1), np.stack([a, m, c], 1)])

        tri, nrm = halves(tri, False), (None if nrm is None else halves(nrm, True))


class MitsubaRenderer:
    """One scene seen by a rig through Mitsuba (see the module doc)."""

    def __init__(self, scene: Scene, rig: Rig, settings: MitsubaSettings = MitsubaSettings(),
                 albedo: Callable[[np.ndarray], np.ndarray] | None = None):
        """``albedo`` (world points (n, 3) -> (n,)) replaces the products' labels."""
        self.mi = load_mitsuba()
        self.scene, self.rig, self.settings, self.albedo = scene, rig, settings, albedo
        mi = self.mi
        proj = rig.projector
        # DN of an albedo-1 surface at the belt centre under white: Mitsuba's projector
        # gives irradiance π · texture / z² on its axis, a diffuse surface the radiance
        # albedo · E / π (measured: the belt's value is exposure x albedo)
        depth = float(np.asarray(proj.t, float)[2])
        scale = settings.optics.exposure_dn * depth ** 2
        side = int(math.isqrt(settings.spp))
        if side * side != settings.spp:
            raise ValueError("mitsuba: spp must be a square number (stratified samples)")
        doc = {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": settings.max_depth, "hide_emitters": True},
            "projector": {"type": "projector", "fov": _fov_deg(proj), "fov_axis": "x",
                          "to_world": device_to_world(mi, proj), "scale": scale,
                          "irradiance": {"type": "bitmap", "filter_type": "nearest", "raw": True,
                                         "bitmap": mi.Bitmap(np.ones((proj.size[1] * TEXELS_PER_PIXEL,
                                                                      proj.size[0] * TEXELS_PER_PIXEL, 1), np.float32))}},
            "belt": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale([3000.0, 3000.0, 1.0]),
                     "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": float(scene.belt.base)}}},
        }
        for ci, cam in enumerate(rig.cameras):
            px, py = _principal_offset(cam)
            doc[f"sensor{ci}"] = {
                "type": "perspective", "fov": _fov_deg(cam), "fov_axis": "x",
                "principal_point_offset_x": px, "principal_point_offset_y": py,
                "to_world": device_to_world(mi, cam), "near_clip": 10.0, "far_clip": 1e5,
                "sampler": {"type": "stratified", "sample_count": settings.spp, "jitter": True},
                "film": {"type": "hdrfilm", "width": cam.size[0], "height": cam.size[1],
                         "rfilter": {"type": "box"}, "pixel_format": "luminance",
                         "component_format": "float32"}}
        for i, placement in enumerate(scene.placements):
            doc[f"object{i}"] = self._mesh(placement, f"object{i}")
        self.mi_scene = mi.load_dict(doc)
        self.params = mi.traverse(self.mi_scene)
        self.sensors = self.mi_scene.sensors()

    def _mesh(self, placement, name: str):
        mi = self.mi
        mesh = placement.world_mesh()
        corners, normals = subdivide(mesh.vertices, mesh.triangles, mesh.normals, self.settings.texel_mm)
        centroids = corners.mean(axis=1)
        albedo = (self.albedo(centroids) if self.albedo is not None
                  else placement.texture().albedo(placement.to_local(centroids))).astype(np.float32)
        n = len(corners)
        bsdf = mi.load_dict({"type": "diffuse", "reflectance": {"type": "mesh_attribute", "name": "face_color"}})
        props = mi.Properties()
        props["bsdf"] = bsdf
        out = mi.Mesh(name, 3 * n, n, props, has_vertex_normals=normals is not None)
        params = mi.traverse(out)
        params["vertex_positions"] = corners.reshape(-1).astype(np.float32)
        params["faces"] = np.arange(3 * n, dtype=np.uint32)
        if normals is not None:
            params["vertex_normals"] = normals.reshape(-1).astype(np.float32)
        params.update()
        out.add_attribute("face_color", 3, np.repeat(albedo, 3))
        return out

    def texture(self, pattern: Pattern) -> np.ndarray:
        """(H, W, 1) x TEXELS_PER_PIXEL float32: the projected values of ``pattern``
        (held per projector pixel, ``gamma``, black level), blurred (the texture keeps
        the projector's aspect ratio, from which Mitsuba takes its vertical field)."""
        optics, proj = self.settings.optics, self.rig.projector
        black = 1.0 / optics.projector_contrast
        value = black + (1.0 - black) * pattern_image(pattern, tuple(proj.size), self.settings.gamma)
        fine = np.repeat(np.repeat(value, TEXELS_PER_PIXEL, axis=0), TEXELS_PER_PIXEL, axis=1)
        if self.settings.projector_blur_px > 0:
            sigma = self.settings.projector_blur_px * TEXELS_PER_PIXEL
            fine = cv2.GaussianBlur(fine, (0, 0), sigma, borderType=cv2.BORDER_CONSTANT)
        return fine[..., None].astype(np.float32)

    def radiance(self, camera_index: int, pattern: Pattern, seed: int = 0) -> np.ndarray:
        """The image Mitsuba renders (H, W) float32, in DN of the 8-bit scale."""
        self.params["projector.irradiance.data"] = self.mi.TensorXf(self.texture(pattern))
        self.params.update()
        image = self.mi.render(self.mi_scene, sensor=self.sensors[camera_index], seed=seed)
        return np.array(image, dtype=np.float32)[..., 0]

    def render_capture(self, patterns: list[Pattern], seed: int = 0) -> Capture:
        """A ``packscan-capture/1`` capture: every camera's images, the scene's truth,
        the rig's calibration (``extra.renderer`` says how it was made)."""
        optics = self.settings.optics
        images = {}
        for ci, cam in enumerate(self.rig.cameras):
            frames = []
            for k, pattern in enumerate(patterns):
                image = self.radiance(ci, pattern, seed=seed * 1000 + k)
                if self.settings.psf_px > 0:
                    image = cv2.GaussianBlur(image, (0, 0), self.settings.psf_px)
                frames.append(quantise(image, optics, (seed, ci, k), full_scale=True))
            images[cam.name] = np.stack(frames)
        cameras = [replace(cam, image_paths=[f"{cam.name}/{i:03d}.png" for i in range(len(patterns))])
                   for cam in self.rig.cameras]
        settings = {k: v for k, v in vars(self.settings).items() if k != "optics"}
        return Capture(projector=replace(self.rig.projector, gamma=1.0), cameras=cameras,
                       patterns=list(patterns), belt=True, calibrated=True, truth=self.scene.truth(),
                       images=images, extra={"renderer": {"name": "mitsuba", "version": self.mi.__version__,
                                                          "variant": self.mi.variant(), **settings}})
