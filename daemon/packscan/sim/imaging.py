"""Imaging models: how a lens, a sensor and a projector turn the scene into images.

The rig's :class:`~packscan.sim.rig.Optics` is one fixed model. A real station's
lens and sensor are neither that model nor any other, so accuracy figures must hold
across a range of them: an :class:`ImagingModel` varies what decides where an edge
falls in the image and how fringes read there:

- the camera PSF (Gaussian sigma, plus a wide scatter halo holding a few % of the
  light) and **area-integrated pixels**: a pixel across an edge of the geometry (an
  object's outline, a crease, a shadow edge, a label edge) averages ``supersample``²
  rays over its area, so it mixes the two surfaces' fringes, as a real pixel does;
- projector defocus growing with distance from the focus (thin lens, Gaussian or a
  defocused lens's pillbox line spread);
- a projector response off the gamma that the capture declares (``gamma_error``);
- one diffuse inter-reflection between the belt and the objects
  (:mod:`packscan.sim.interreflect`);
- vignetting, exposure, ambient light, shot and read noise, 8- or 10-bit output
  (16-bit PNG, the sensor's counts as they are or scaled to full scale).

``None`` fields keep the rig's optics; :data:`IMAGING_MODELS` holds named models,
:func:`draw_imaging_model` a random one from realistic ranges. The default model is
today's renderer, bit for bit.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from ..errors import PackscanError
from .rig import Optics

PROJECTOR_PSFS = ("gaussian", "disc")
SIXTEEN_BIT = ("raw", "full")
_OPTICS_OVERRIDES = ("camera_blur_px", "projector_defocus_px", "projector_focus_mm",
                     "projector_aperture_mm", "vignetting_power", "exposure_dn", "ambient",
                     "full_well_e", "read_noise_dn", "bit_depth")


@dataclass(frozen=True)
class ImagingModel:
    """One imaging model (units in brackets; ``None``: the rig's optics).

    - ``camera_blur_px``: Gaussian sigma of the camera PSF [camera px];
      ``psf_halo``: fraction of the light spread into a halo of sigma
      ``psf_halo_px`` (lens scatter and flare).
    - ``supersample``: k; a pixel across an edge of the geometry integrates k x k
      rays over its area (1: one ray through its centre, today's renderer).
    - ``projector_defocus_px``, ``projector_focus_mm``, ``projector_aperture_mm``: as
      in :class:`~packscan.sim.rig.Optics`; ``projector_psf``: ``gaussian`` or
      ``disc`` (the pillbox of a defocused lens, same variance).
    - ``declared_gamma``: the gamma written into the capture; the projector really
      shows ``value ** (declared_gamma + gamma_error)``.
    - ``interreflection``: strength of one diffuse bounce between belt and objects
      (1: Lambertian surfaces; 0: off).
    - ``vignetting_power``, ``exposure_dn``, ``ambient``, ``full_well_e``,
      ``read_noise_dn``, ``bit_depth``: as in :class:`~packscan.sim.rig.Optics`;
      ``sixteen_bit``: how a deeper sensor's counts sit in its 16-bit PNG: ``raw``
      (0 .. 2^bits - 1, as the rig's optics alone render them) or ``full`` (scaled to
      0 .. 65535, the PNG sample-depth scaling; what the decoder's thresholds expect).
    """

    name: str = "today"
    camera_blur_px: float | None = None
    psf_halo: float = 0.0
    psf_halo_px: float = 12.0
    supersample: int = 1
    projector_defocus_px: float | None = None
    projector_focus_mm: float | None = None
    projector_aperture_mm: float | None = None
    projector_psf: str = "gaussian"
    declared_gamma: float | None = None
    gamma_error: float = 0.0
    interreflection: float = 0.0
    vignetting_power: float | None = None
    exposure_dn: float | None = None
    ambient: float | None = None
    full_well_e: float | None = None
    read_noise_dn: float | None = None
    bit_depth: int | None = None
    sixteen_bit: str = "raw"

    def __post_init__(self):
        if self.projector_psf not in PROJECTOR_PSFS:
            raise PackscanError(f"imaging model {self.name!r}: projector_psf {self.projector_psf!r}: "
                                f"one of {', '.join(PROJECTOR_PSFS)}")
        if not 1 <= int(self.supersample) <= 8:
            raise PackscanError(f"imaging model {self.name!r}: supersample {self.supersample}: 1..8")
        if self.sixteen_bit not in SIXTEEN_BIT:
            raise PackscanError(f"imaging model {self.name!r}: sixteen_bit {self.sixteen_bit!r}: "
                                f"one of {', '.join(SIXTEEN_BIT)}")
        if self.bit_depth not in (None, 8, 10, 12):
            raise PackscanError(f"imaging model {self.name!r}: bit_depth {self.bit_depth}: 8, 10 or 12")

    @property
    def is_default(self) -> bool:
        """Renders exactly as the rig's optics alone (today's renderer)."""
        return replace(self, name=ImagingModel.name) == ImagingModel()

    def declared(self, optics: Optics) -> float:
        """The gamma a capture declares."""
        return float(optics.projector_gamma if self.declared_gamma is None else self.declared_gamma)

    def optics(self, optics: Optics) -> Optics:
        """The optics the images are rendered with: ``optics`` with this model's
        overrides, and the projector's true gamma."""
        changes = {k: getattr(self, k) for k in _OPTICS_OVERRIDES if getattr(self, k) is not None}
        true_gamma = self.declared(optics) + float(self.gamma_error)
        if true_gamma <= 0:
            raise PackscanError(f"imaging model {self.name!r}: true gamma {true_gamma:g} is not positive")
        return replace(optics, projector_gamma=true_gamma, **changes)

    def to_json(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}


def imaging_model_from_dict(d: dict, where: str = "imaging model") -> ImagingModel:
    """An :class:`ImagingModel` from a JSON/TOML table; unknown keys: one-line error."""
    known = {f.name for f in fields(ImagingModel)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise PackscanError(f"{where}: unknown keys {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    return ImagingModel(**d)


# Named models for the fixed-scene accuracy tests: today's, and three that bracket a
# real station (a sharp 10-bit camera, a soft dim one with a defocused projector, and a
# video-mode projector at gamma 2.2 whose real response is steeper).
IMAGING_MODELS: dict[str, ImagingModel] = {
    "today": ImagingModel(),
    "sharp": ImagingModel(
        name="sharp", camera_blur_px=0.3, supersample=4, projector_defocus_px=0.4,
        projector_focus_mm=700.0, projector_aperture_mm=4.0, gamma_error=0.2, interreflection=1.0,
        vignetting_power=4.0, exposure_dn=220.0, full_well_e=10000.0, read_noise_dn=0.5, bit_depth=10,
        sixteen_bit="full"),
    "soft": ImagingModel(
        name="soft", camera_blur_px=1.5, psf_halo=0.02, supersample=4, projector_defocus_px=0.8,
        projector_focus_mm=620.0, projector_aperture_mm=12.0, projector_psf="disc", gamma_error=-0.2,
        interreflection=1.0, vignetting_power=5.0, exposure_dn=130.0, ambient=0.05, full_well_e=4000.0,
        read_noise_dn=2.0, bit_depth=8),
    "video": ImagingModel(
        name="video", camera_blur_px=0.8, psf_halo=0.01, supersample=3, projector_defocus_px=0.6,
        projector_focus_mm=760.0, projector_aperture_mm=8.0, declared_gamma=2.2, gamma_error=0.15,
        interreflection=1.0, vignetting_power=3.0, exposure_dn=180.0, full_well_e=6000.0,
        read_noise_dn=1.0, bit_depth=8),
}


def imaging_model(name: str) -> ImagingModel:
    """A named model (:data:`IMAGING_MODELS`); unknown names: one-line error."""
    if name not in IMAGING_MODELS:
        raise PackscanError(f"imaging model {name!r}: unknown (known: {', '.join(IMAGING_MODELS)})")
    return IMAGING_MODELS[name]


def draw_imaging_model(rng: np.random.Generator, name: str = "random") -> ImagingModel:
    """A random model from realistic ranges: camera PSF sigma 0.3-1.5 px with a 0-3 %
    halo, 4 x 4 area-integrated edge pixels, projector blur 0.3-1.0 px at a focus
    600-800 mm from it growing with an aperture of 3-12 mm (Gaussian or pillbox),
    declared gamma 1 (a quarter of the time 2.2) off by up to ±0.2, inter-reflection
    at 0.5-1 of Lambertian, vignetting cos^2-cos^5, exposure 120-230 DN, ambient
    1-6 %, full well 3000-12000 e-, read noise 0.4-2.5 DN, 8 or 10 bits (10: 16-bit
    PNG at full scale)."""
    u = rng.uniform
    return ImagingModel(
        name=name, camera_blur_px=u(0.3, 1.5), psf_halo=u(0.0, 0.03), supersample=4,
        projector_defocus_px=u(0.3, 1.0), projector_focus_mm=u(600.0, 800.0),
        projector_aperture_mm=u(3.0, 12.0), projector_psf=str(rng.choice(PROJECTOR_PSFS)),
        declared_gamma=2.2 if rng.random() < 0.25 else 1.0, gamma_error=u(-0.2, 0.2),
        interreflection=u(0.5, 1.0), vignetting_power=u(2.0, 5.0), exposure_dn=u(120.0, 230.0),
        ambient=u(0.01, 0.06), full_well_e=u(3000.0, 12000.0), read_noise_dn=u(0.4, 2.5),
        bit_depth=int(rng.choice([8, 10])), sixteen_bit="full")
