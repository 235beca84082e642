"""The simulated conveyor: parts arriving at the station, a photo-eye, truth per part.

Time ``t`` is in seconds on the simulation's own clock (starting at 0); positions in mm
in the belt frame (+x travel, the station centred on x = 0). Parts are generated lazily
in arrival order, deterministically for a seed: SKU drawn by weight, lateral offset and
yaw jitter (guide rails, when set, keep each part's footprint within their width and
square up a part too skewed to pass between them), spacing either a gap between parts
(trailing to leading edge) or a fixed pitch set by a rate. The photo-eye at ``photo_eye_x_mm`` (upstream of the station) is
blocked while a part's footprint is over it; its events are the leading edge (blocked)
and the trailing edge (cleared) passing it.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass, field, replace

import numpy as np

from ..config.schema import ConfigError, Key, MapOf, Section, validate
from ..errors import PackscanError
from .products import PRODUCT_TYPES, Placement, Product, product_from_dict
from .scene import Scene
from .texture import BeltTexture

_DIMENSIONS = sorted({k for spec in PRODUCT_TYPES.values() for k in spec})

SKU_SCHEMA = Section({
    "type": Key("str", doc="product shape", choices=tuple(PRODUCT_TYPES)),
    "role": Key("str", "package", "package or inner (initial package, for V0)",
                choices=("package", "inner")),
    "weight": Key("float", 1.0, "relative frequency of this SKU on the line", lo=0, hi=1e6),
    **{name: Key("float", None, f"{name} (mm; which ones apply depends on type)", lo=0, hi=1000)
       for name in _DIMENSIONS},
}, doc="one SKU's product as the simulated line makes it")

CONVEYOR_SCHEMA = Section({
    "speed_mm_s": Key("float", 250.0, "belt speed", lo=1, hi=5000),
    "gap_mm": Key("float", 300.0, "mean gap between parts (trailing to leading edge)", lo=0,
                  hi=100000),
    "gap_jitter_mm": Key("float", 50.0, "standard deviation of the gap", lo=0, hi=100000),
    "rate_per_min": Key("float", 0.0, "parts per minute at a fixed pitch (0: use gap_mm)", lo=0,
                        hi=6000),
    "photo_eye_x_mm": Key("float", -500.0, "photo-eye position along the belt (station at 0)",
                          lo=-100000, hi=0),
    "lateral_jitter_mm": Key("float", 15.0, "standard deviation of the across-belt offset",
                             lo=0, hi=1000),
    "yaw_jitter_deg": Key("float", 4.0, "standard deviation of the part's yaw", lo=0, hi=90),
    "guide_width_mm": Key("float", 0.0, "clear width between the guide rails, centred on the "
                          "belt (0: no rails)", lo=0, hi=5000),
    "belt_albedo": Key("float", 0.6, "albedo of the belt surface", lo=0.15, hi=0.9),
    "seed": Key("int", 0, "random seed of the line", lo=0, hi=2 ** 63 - 1),
    "skus": MapOf(SKU_SCHEMA, "SKU -> product description", min_count=1),
}, doc="the simulated conveyor and the products it carries")


@dataclass(frozen=True)
class PhotoEyeEvent:
    time: float       # s
    part_id: int
    blocked: bool     # True: leading edge arrived; False: trailing edge left


@dataclass(frozen=True)
class Part:
    """One part on the belt. ``lead_time`` is when its leading edge passes the
    photo-eye; ``lead_offset``/``trail_offset`` (mm) are its footprint's reach ahead of
    and behind its centre along x."""

    id: int
    sku: str
    placement: Placement   # x is unused (set by :meth:`Conveyor.placement_at`)
    lead_time: float
    lead_offset: float
    trail_offset: float

    @property
    def length_x(self) -> float:
        return self.lead_offset + self.trail_offset


@dataclass
class Conveyor:
    """A belt carrying parts of ``skus`` (SKU -> :class:`Product`) past the station."""

    skus: dict[str, Product]
    weights: dict[str, float] = field(default_factory=dict)
    speed_mm_s: float = 250.0
    gap_mm: float = 300.0
    gap_jitter_mm: float = 50.0
    rate_per_min: float = 0.0
    photo_eye_x_mm: float = -500.0
    lateral_jitter_mm: float = 15.0
    yaw_jitter_deg: float = 4.0
    guide_width_mm: float = 0.0   # 0: no guide rails
    belt: BeltTexture = field(default_factory=BeltTexture)
    seed: int = 0
    retain_parts: int = 10000
    _parts: list[Part] = field(default_factory=list, repr=False)  # the retained, oldest first
    _rng: np.random.Generator | None = field(default=None, repr=False)

    def __post_init__(self):
        if not self.skus:
            raise PackscanError("conveyor: needs at least one SKU")
        self._rng = np.random.default_rng([0xC0FE, self.seed])
        names = list(self.skus)
        w = np.array([self.weights.get(n, 1.0) for n in names], dtype=float)
        if w.sum() <= 0:
            raise PackscanError("conveyor: SKU weights must not all be 0")
        self._sku_names, self._sku_p = names, w / w.sum()
        if self.guide_width_mm > 0:
            for name, product in self.skus.items():
                lo, hi = _across_belt_reach(Placement(product))
                if hi - lo > self.guide_width_mm:
                    raise PackscanError(
                        f"conveyor.skus.{name}: {hi - lo:.1f} mm across the belt, wider than "
                        f"conveyor.guide_width_mm = {self.guide_width_mm:g}")
        self._lead_times: list[float] = []   # parallel to _parts, for bisection
        self._first = 0                      # id of _parts[0]
        self._count = 0                      # parts made so far
        self._longest_s = 0.0                # longest part's time to pass a point

    # ------------------------------------------------------------------ parts
    def _next_part(self) -> Part:
        rng = self._rng
        sku = str(rng.choice(self._sku_names, p=self._sku_p))
        yaw = float(rng.normal(0.0, self.yaw_jitter_deg))
        y = float(np.clip(rng.normal(0.0, self.lateral_jitter_mm), -150.0, 150.0))
        placement = Placement(self.skus[sku], 0.0, 0.0, yaw, int(rng.integers(1 << 31)))
        if self.guide_width_mm > 0:
            placement, y = self._between_guides(placement, y)
        xs = placement.world_mesh().vertices[:, 0]   # the x reach does not depend on y
        placement._cache.clear()  # keep parts small: meshes are rebuilt when rendered
        placement = replace(placement, y=y)
        lead, trail = float(xs.max()), float(-xs.min())
        if not self._parts:
            t = 0.0
        else:
            prev = self._parts[-1]
            if self.rate_per_min > 0:
                t = prev.lead_time + 60.0 / self.rate_per_min
                # never overlapping the previous part, whatever the rate
                t = max(t, prev.lead_time + (prev.length_x + 1.0) / self.speed_mm_s)
            else:
                gap = max(1.0, rng.normal(self.gap_mm, self.gap_jitter_mm))
                t = prev.lead_time + (prev.length_x + gap) / self.speed_mm_s
        part = Part(self._count, sku, placement, t, lead, trail)
        self._count += 1
        self._parts.append(part)
        self._lead_times.append(t)
        self._longest_s = max(self._longest_s, part.length_x / self.speed_mm_s)
        excess = len(self._parts) - self.retain_parts
        if excess > self.retain_parts // 10:  # forget the oldest in batches
            del self._parts[:excess], self._lead_times[:excess]
            self._first += excess
        return part

    def _between_guides(self, placement: Placement, y: float) -> tuple[Placement, float]:
        """A part at ``y`` = 0 and the offset the rails allow it: a part too skewed to
        fit between them is squared up (yaw 0, as a rail would turn it), and the offset
        is clipped so its footprint touches a rail at most."""
        half = self.guide_width_mm / 2.0
        lo, hi = _across_belt_reach(placement)
        if hi - lo > self.guide_width_mm:
            placement._cache.clear()
            placement = replace(placement, yaw_deg=0.0)
            lo, hi = _across_belt_reach(placement)
        return placement, float(np.clip(y, -half - lo, half - hi))

    def _generate_until(self, t: float) -> None:
        while not self._parts or self._parts[-1].lead_time <= t:
            self._next_part()

    def _between(self, t0: float, t1: float) -> list[Part]:
        """Retained parts whose leading edge passes the photo-eye in [t0, t1]."""
        self._generate_until(t1)
        i = bisect.bisect_left(self._lead_times, t0)
        j = bisect.bisect_right(self._lead_times, t1)
        return self._parts[i:j]

    def parts_until(self, t: float) -> list[Part]:
        """The retained parts (the newest ``retain_parts``) whose leading edge has
        reached the photo-eye by time ``t``."""
        self._generate_until(t)
        return self._parts[:bisect.bisect_right(self._lead_times, t)]

    def part(self, part_id: int) -> Part:
        """Part ``part_id`` (made on demand); the oldest are forgotten beyond the
        newest ``retain_parts`` — asking for one is a one-line error."""
        if part_id < self._first:
            raise PackscanError(f"conveyor: part {part_id} is no longer kept (only the newest "
                                f"{self.retain_parts} parts are; the oldest kept is {self._first})")
        while self._count <= part_id:
            self._next_part()
        return self._parts[part_id - self._first]

    # ------------------------------------------------------------------ motion
    def centre_x(self, part_id: int, t: float) -> float:
        """x (mm) of the part's centre at time ``t``."""
        p = self.part(part_id)
        return self.photo_eye_x_mm + self.speed_mm_s * (t - p.lead_time) - p.lead_offset

    def station_time(self, part_id: int) -> float:
        """When the part's centre is under the station (x = 0), s."""
        p = self.part(part_id)
        return p.lead_time + (p.lead_offset - self.photo_eye_x_mm) / self.speed_mm_s

    def placement_at(self, part_id: int, t: float) -> Placement:
        """The part where it is at time ``t``."""
        return replace(self.part(part_id).placement, x=self.centre_x(part_id, t), _cache={})

    def photo_eye_events(self, t0: float, t1: float) -> list[PhotoEyeEvent]:
        """Photo-eye edges with ``t0 <= time < t1``, in time order."""
        events = []
        for p in self._between(t0 - self._longest_s - 1.0, t1):
            blocked = p.lead_time
            cleared = p.lead_time + p.length_x / self.speed_mm_s
            if t0 <= blocked < t1:
                events.append(PhotoEyeEvent(blocked, p.id, True))
            if t0 <= cleared < t1:
                events.append(PhotoEyeEvent(cleared, p.id, False))
        return sorted(events, key=lambda e: e.time)

    def photo_eye_blocked(self, t: float) -> bool:
        return any(p.lead_time <= t < p.lead_time + p.length_x / self.speed_mm_s
                   for p in self._between(t - self._longest_s - 1.0, t))

    def _near_station(self, t: float, reach_mm: float) -> list[Part]:
        """Retained parts whose footprint is within ``reach_mm`` of x = 0 at time t."""
        v, eye = self.speed_mm_s, self.photo_eye_x_mm
        # leading edge x(t) = eye + v (t - lead) must lie in (-reach, reach + length)
        candidates = self._between(t - (reach_mm + v * self._longest_s - eye) / v - 1.0,
                                   t - (-reach_mm - eye) / v + 1.0)
        return [p for p in candidates
                if -reach_mm - p.lead_offset < self.centre_x(p.id, t) < reach_mm + p.trail_offset]

    def nearest_part(self, t: float) -> int:
        """Id of the part whose centre is nearest the station (x = 0) at time ``t``."""
        reach = 1000.0
        while True:
            near = self._near_station(t, reach)
            if near:
                return min(near, key=lambda p: abs(self.centre_x(p.id, t))).id
            reach *= 2.0
            if reach > 1e7:
                raise PackscanError(f"conveyor: no part near the station at t = {t:.3f} s")

    def scene_at(self, t: float, reach_mm: float = 700.0) -> Scene:
        """Everything within ``reach_mm`` of the station at time ``t``, as a scene
        (the part ids are in the scene name and in ``part_ids``, in placement order)."""
        near = [p.id for p in self._near_station(t, reach_mm)]
        placements = tuple(self.placement_at(i, t) for i in near)
        return Scene("parts " + " ".join(str(i) for i in near) if near else "belt",
                     placements, self.belt, part_ids=tuple(near))

    def scenes_during(self, t0: float, frame_period_s: float, count: int,
                      reach_mm: float = 700.0) -> list[Scene]:
        """The station at ``count`` frame times ``t0 + i·frame_period_s`` — the scenes
        of a capture taken while the belt keeps moving (for
        :func:`~packscan.sim.render.render_moving_capture`)."""
        return [self.scene_at(t0 + i * frame_period_s, reach_mm) for i in range(count)]

    def truth(self, part_id: int, t: float | None = None) -> dict:
        """The truth of a part (``truth.objects[i]`` shape) plus ``part_id`` and
        ``sku``; ``t`` places it (default: centred at the station)."""
        t = self.station_time(part_id) if t is None else t
        p = self.part(part_id)
        return {**self.placement_at(part_id, t).truth(), "part_id": p.id, "sku": p.sku}


def _across_belt_reach(placement: Placement) -> tuple[float, float]:
    """The least and greatest y (mm) of a placed part's mesh, relative to its centre."""
    ys = placement.world_mesh().vertices[:, 1] - placement.y
    return float(ys.min()), float(ys.max())


def conveyor_from_config(section: dict, file: str = "config") -> Conveyor:
    """Build a :class:`Conveyor` from a ``[conveyor]`` table (see
    :data:`CONVEYOR_SCHEMA`); raises :class:`ConfigError` listing every problem, each
    line ``FILE: conveyor.key: what``."""
    doc, errors = validate({"conveyor": section or {}}, Section({"conveyor": CONVEYOR_SCHEMA}), file)
    if errors:
        raise ConfigError(errors)
    value = doc["conveyor"]
    skus, weights = {}, {}
    for name, entry in value["skus"].items():
        desc = {k: v for k, v in entry.items() if v is not None and k != "weight"}
        try:
            skus[name] = product_from_dict(desc, f"conveyor.skus.{name}")
        except PackscanError as err:
            raise ConfigError([f"{file}: {err}"]) from None
        weights[name] = entry["weight"]
    try:
        return Conveyor(skus=skus, weights=weights, speed_mm_s=value["speed_mm_s"],
                        gap_mm=value["gap_mm"], gap_jitter_mm=value["gap_jitter_mm"],
                        rate_per_min=value["rate_per_min"],
                        photo_eye_x_mm=value["photo_eye_x_mm"],
                        lateral_jitter_mm=value["lateral_jitter_mm"],
                        yaw_jitter_deg=value["yaw_jitter_deg"],
                        guide_width_mm=value["guide_width_mm"],
                        belt=BeltTexture(base=value["belt_albedo"], seed=value["seed"]),
                        seed=value["seed"])
    except PackscanError as err:   # an SKU wider than the guide rails
        raise ConfigError([f"{file}: {err}"]) from None
