"""``packscan judge``: the verdict for a package measured by hand (QA's manual check).

Same rules and the same verdict JSON as ``packscan measure --recipes F --sku S``. The
figures the recipe declares (tea kind, price, packaging cost and mass, materials) can be
given for this one package instead; ``--gross-mass`` is a weighed gross mass, as the
checkweigher gives the station (GROSS_MASS_G).
"""
from __future__ import annotations

import dataclasses
import json
import math

from ..compliance import BoxFigures, BoxUncertainty, Recipe, judge, rules
from ..compliance.model import Materials
from ..config.recipes import load_recipes
from ..errors import PackscanError

DEFAULT_RECIPES = "config/recipes.toml"


def _positive(value: str, option: str, allow_zero: bool = False, unit: str = "mm") -> float:
    try:
        x = float(value)
    except ValueError:
        raise PackscanError(f"judge: {option}: {value!r} is not a number") from None
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        raise PackscanError(f"judge: {option}: {value} must be {'>= 0' if allow_zero else '> 0'} {unit}")
    return x


def _materials(text: str) -> Materials:
    names = [] if text.strip() == "none" else [n.strip() for n in text.split(",")]
    unknown = [n for n in names if n not in rules.RESTRICTED_MATERIALS]
    if unknown:
        raise PackscanError(f"judge: --materials: {unknown[0]!r} is not allowed (allowed: 'none' "
                            f"or a comma list of {', '.join(rules.RESTRICTED_MATERIALS)})")
    return Materials(**{n: n in names for n in rules.RESTRICTED_MATERIALS})


def _declared(recipe: Recipe, args) -> Recipe:
    """The recipe with the figures given on the command line in place of its own."""
    changes = {}
    for option, field, unit in (("price", "price_yuan", "yuan"),
                                ("packaging_cost", "packaging_cost_yuan", "yuan"),
                                ("packaging_mass", "packaging_mass_g", "g")):
        value = getattr(args, option)
        if value is not None:
            changes[field] = _positive(value, f"--{option.replace('_', '-')}",
                                       allow_zero=option != "price", unit=unit)
    if args.materials is not None:
        changes["materials"] = _materials(args.materials)
    if args.tea_kind is not None:
        teas = [i for i, p in enumerate(recipe.products) if recipe.kind_of(p) == "tea"]
        if recipe.edition != "2021" or not teas:
            raise PackscanError(f"judge: --tea-kind: recipe {recipe.sku} holds no 2021 tea")
        changes["products"] = tuple(dataclasses.replace(p, tea_kind=args.tea_kind) if i in teas else p
                                    for i, p in enumerate(recipe.products))
    return dataclasses.replace(recipe, **changes) if changes else recipe


def handler(args) -> int:
    box = BoxFigures(*(_positive(getattr(args, a), f"--{a}") for a in ("length", "width", "height")))
    layers = None
    if args.layers is not None:
        try:
            layers = int(args.layers)
        except ValueError:
            raise PackscanError(f"judge: --layers: {args.layers!r} is not a whole number") from None
        if layers < 1:
            raise PackscanError(f"judge: --layers: {layers} must be >= 1")
    u = None
    if args.uncertainty is not None:
        x = _positive(args.uncertainty, "--uncertainty", allow_zero=True)
        u = BoxUncertainty(x, x, x)
    gross = None if args.gross_mass is None else _positive(args.gross_mass, "--gross-mass", unit="g")
    book = load_recipes(args.recipes)
    recipe = _declared(book.by_sku(args.sku), args)
    options = book.options
    if args.no_guard_band:
        options = dataclasses.replace(options, guard_band=False)
    verdict = judge(recipe, box, u, layers, options, gross_mass_g=gross).to_json()
    print(json.dumps(verdict, indent=2, ensure_ascii=False))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("judge", help="judge a package measured by hand (GB 23350)",
                              description=__doc__.splitlines()[0])
    p.add_argument("--sku", required=True, help="recipe to judge with")
    p.add_argument("--length", required=True, metavar="MM", help="circumscribed cuboid length, mm")
    p.add_argument("--width", required=True, metavar="MM", help="width, mm")
    p.add_argument("--height", required=True, metavar="MM", help="height, mm")
    p.add_argument("--layers", metavar="N", help="counted packaging layers (default: the recipe's)")
    p.add_argument("--uncertainty", metavar="MM",
                   help="expanded uncertainty (k = 2) of each dimension, mm; without it and with "
                        "the guard band on, the void ratio is indeterminate")
    p.add_argument("--gross-mass", metavar="G",
                   help="weighed gross mass of the package, g (tea: packaging mass = gross - net)")
    p.add_argument("--tea-kind", choices=rules.TEA_KINDS,
                   help="kind of tea (Amendment 2's k: pressed 9, named 20, substitute 60, other 13) "
                        "for the recipe's tea products")
    p.add_argument("--price", metavar="YUAN", help="sales price of the package, yuan")
    p.add_argument("--packaging-cost", metavar="YUAN", help="packaging cost, yuan")
    p.add_argument("--packaging-mass", metavar="G", help="packaging mass, g (used when no --gross-mass)")
    p.add_argument("--materials", metavar="LIST",
                   help="restricted materials the packaging uses: 'none' or a comma list of "
                        + ", ".join(rules.RESTRICTED_MATERIALS))
    p.add_argument("--no-guard-band", action="store_true",
                   help="plain comparison X <= limit (ignores the file's guard_band setting)")
    p.add_argument("--recipes", default=DEFAULT_RECIPES, metavar="FILE",
                   help=f"recipes file (default {DEFAULT_RECIPES})")
    p.set_defaults(func=handler)
