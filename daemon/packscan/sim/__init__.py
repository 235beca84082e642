"""The simulated line: a ray-cast projector, cameras, products and a conveyor.

Public API (used by the daemon's simulated devices, the measurement tests and
``packscan simulate``):

- :func:`default_rig`, :class:`Rig`, :data:`RIG_SCHEMA`, :func:`rig_from_config`
- :func:`render_capture` and :class:`SceneRenderer` (per-pose geometry cache,
  one frame per call); :func:`render_moving_capture` (a new pose per image)
- :func:`scene_by_name`, :func:`builtin_scene_names`, :func:`random_scene`,
  :class:`Scene`, :class:`Placement`, :func:`product`, :func:`product_from_dict`
- :class:`ImagingModel`, :data:`IMAGING_MODELS`, :func:`imaging_model`,
  :func:`draw_imaging_model`: imaging models (PSF, area-integrated pixels, projector
  defocus and gamma, inter-reflection, noise, bit depth) that ``render_capture`` takes
- :class:`Conveyor`, :data:`CONVEYOR_SCHEMA`, :func:`conveyor_from_config`
"""
from ..capture.patterns import default_sequence, named_sequence
from .conveyor import CONVEYOR_SCHEMA, Conveyor, Part, PhotoEyeEvent, conveyor_from_config
from .imaging import IMAGING_MODELS, ImagingModel, draw_imaging_model, imaging_model
from .products import PRODUCT_TYPES, Placement, Product, product, product_from_dict
from .render import PixelGeometry, SceneRenderer, render_capture, render_moving_capture
from .rig import RIG_SCHEMA, Optics, Rig, build_rig, default_rig, perturbed_rig, rig_from_capture, rig_from_config
from .scene import Board, Scene, builtin_scene_descriptions, builtin_scene_names, random_scene, scene_by_name

__all__ = [
    "Board", "CONVEYOR_SCHEMA", "Conveyor", "Part", "PhotoEyeEvent", "conveyor_from_config",
    "IMAGING_MODELS", "ImagingModel", "draw_imaging_model", "imaging_model",
    "PRODUCT_TYPES", "Optics", "PixelGeometry", "Placement", "Product", "RIG_SCHEMA", "Rig",
    "Scene", "SceneRenderer", "build_rig", "builtin_scene_descriptions", "builtin_scene_names",
    "default_rig", "default_sequence", "named_sequence", "perturbed_rig", "product", "product_from_dict",
    "random_scene", "render_capture", "render_moving_capture", "rig_from_capture",
    "rig_from_config", "scene_by_name",
]
