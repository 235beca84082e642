"""Teaching a 2009-edition recipe's V0 from a measurement (``packscan teach`` and the web
interface's teach action share it)."""
from __future__ import annotations

from datetime import datetime, timezone

from ..compliance.measurement import v0_from_measurement
from .recipes import load_recipes, teach_v0


def teach_from_measurement(recipes: str, sku: str, measurement: dict, source: str,
                           product: int | None = None, when: datetime | None = None) -> dict:
    """Store V0 from a measurement dict into recipe ``sku``; returns what was written."""
    v0, u_v0 = v0_from_measurement(measurement, load_recipes(recipes).options.dimensions)
    when = when or datetime.now(timezone.utc)
    box = measurement["box"]
    what = (f"{source} (box {box['length']:.1f} x {box['width']:.1f} x {box['height']:.1f} mm"
            + (", no uncertainty stated)" if u_v0 is None else ")"))
    index = teach_v0(recipes, sku, v0, u_v0, what, when, product)
    return {"sku": sku, "product": index + 1, "v0_mm3": round(v0, 1),
            "v0_uncertainty_mm3": None if u_v0 is None else round(u_v0, 1),
            "taught": when.isoformat(timespec="seconds"), "source": source}
