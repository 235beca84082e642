"""``packscan teach``: measure a commodity's initial package once and store its V0.

For recipes of the 2009 edition, whose V0 is the measured circumscribed-cuboid volume
of the commodity's initial package. The value is written into the recipes file in
place, with a comment saying when and from which capture.
"""
from __future__ import annotations

import json

from ..capture import read_capture
from ..config.teach import teach_from_measurement
from ..errors import PackscanError
from .judge import DEFAULT_RECIPES


def measure_for_teach(capture_path: str) -> dict:
    """The ``packscan-measurement/1`` dict of a capture (the measuring engine)."""
    try:
        from ..measure import measure_capture
    except ImportError:
        raise PackscanError("teach: the measuring engine (packscan.measure.measure_capture) "
                            "is not available in this build") from None
    return measure_capture(read_capture(capture_path)).to_json()


def handler(args) -> int:
    product = None
    if args.product is not None:
        if args.product < 1:
            raise PackscanError(f"teach: --product: {args.product} must be >= 1")
        product = args.product - 1
    measurement = measure_for_teach(args.capture)
    result = teach_from_measurement(args.recipes, args.sku, measurement,
                                    f"capture {args.capture}", product)
    print(json.dumps(result, ensure_ascii=False))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("teach", help="store a measured V0 into a 2009-edition recipe",
                              description=__doc__.splitlines()[0])
    p.add_argument("capture", metavar="CAPTURE", help="capture folder of the initial package")
    p.add_argument("--sku", required=True, help="recipe to teach")
    p.add_argument("--product", type=int, metavar="N",
                   help="which product of the recipe was measured (1-based; needed when several)")
    p.add_argument("--recipes", default=DEFAULT_RECIPES, metavar="FILE",
                   help=f"recipes file to edit in place (default {DEFAULT_RECIPES})")
    p.set_defaults(func=handler)
