"""Builders shared by the compliance tests: recipes and boxes from a few numbers."""
from __future__ import annotations

import pytest

from packscan.compliance import BoxFigures, BoxUncertainty, Product, Recipe


def build_recipe(edition="2021", category="tea", q=100.0, unit="g", pieces=1, layers=2,
                 k=None, kind=None, v0=None, u_v0=None, products=None, basis=None,
                 size_range=None, sku="TEST", tea_kind=None, **declared) -> Recipe:
    """``declared``: further Recipe fields (price_yuan, packaging_mass_g, materials, limits...)."""
    if products is None:
        products = (Product(net_content=q, unit=unit, pieces=pieces, k=k, kind=kind,
                            v0_mm3=v0, v0_uncertainty_mm3=u_v0, tea_kind=tea_kind),)
    return Recipe(sku=sku, index=7, name="test", edition=edition, category=category,
                  layers=layers, products=tuple(products), size_range=size_range,
                  mixed_limit_basis=basis, **declared)


@pytest.fixture
def recipe():
    return build_recipe


@pytest.fixture
def box():
    def make(length, width, height):
        return BoxFigures(float(length), float(width), float(height))
    return make


@pytest.fixture
def unc():
    def make(u):
        return BoxUncertainty(float(u), float(u), float(u))
    return make
