"""The recipes file's new keys, and recipes refused at load as non-compliant by design:
one line naming the recipe and the rule."""
from __future__ import annotations

import pytest

from packscan.compliance import BoxFigures, BoxUncertainty, judge
from packscan.config.recipes import load_recipes
from packscan.config.schema import ConfigError

MOONCAKE = """\
format = "packscan-recipes/1"

[recipes.MOON]
index = 1
edition = "2021"
category = "mooncake"
layers = 3
price_yuan = 168.0
packaging_cost_yuan = 18.5
materials.precious_metal = false
materials.redwood = false

[[recipes.MOON.products]]
name = "mooncake"
net_content = 100.0
unit = "g"
pieces = 4

[recipes.ZONG]
index = 2
edition = "2021"
category = "zongzi"
layers = 2
mixed_limit_basis = "largest"

[[recipes.ZONG.products]]
net_content = 150.0
unit = "g"
pieces = 6
value_yuan = 60.0

[[recipes.ZONG.products]]
name = "salted egg"
net_content = 60.0
unit = "g"
pieces = 4
kind = "other_food"
k = 5.0
value_yuan = 40.0

[recipes.TEA]
index = 3
edition = "2021"
category = "tea"
layers = 3
packaging_mass_g = 400.0

[[recipes.TEA.products]]
net_content = 250.0
unit = "g"
tea_kind = "named"
"""


def load(tmp_path, text):
    path = tmp_path / "recipes.toml"
    path.write_text(text, encoding="utf-8")
    return path, load_recipes(path)


def test_the_new_keys_load(tmp_path):
    _, book = load(tmp_path, MOONCAKE)
    moon, tea = book.by_sku("MOON"), book.by_sku("TEA")
    assert moon.price_yuan == 168.0 and moon.packaging_cost_yuan == 18.5
    assert moon.materials.precious_metal is False and moon.materials.redwood is False
    assert tea.products[0].tea_kind == "named" and tea.packaging_mass_g == 400.0
    assert book.by_sku("ZONG").products[1].value_yuan == 40.0
    assert book.options.gross_mass_uncertainty_g == 0.5
    v = judge(tea, BoxFigures(250, 200, 150), BoxUncertainty(0.5, 0.5, 0.5), options=book.options)
    assert v.figures["products"][0]["k"] == 20.0


REFUSED = [  # (replace this, with this) in MOONCAKE -> the one error line after "FILE: "
    # eggs worth 80 yuan beside zongzi worth 60
    ('value_yuan = 40.0', 'value_yuan = 80.0',
     "recipes.ZONG: refused as non-compliant by design: zongzi not packed with other products "
     "worth more than the zongzi (other products 80 yuan, zongzi 60 yuan; GB 23350-2021 "
     "Amendment 1"),
    ('materials.redwood = false', 'materials.redwood = true',
     "recipes.MOON: refused as non-compliant by design: no precious metals or redwood in the "
     "packaging (declared: redwood; GB 23350-2021 Amendment 1"),
    # 26 / 168 = 15.48 % > 15 %
    ('packaging_cost_yuan = 18.5', 'packaging_cost_yuan = 26.0',
     "recipes.MOON: refused as non-compliant by design: packaging cost at most 15 % of the price "
     "for a price above 100 yuan (packaging cost 26 yuan / price 168 yuan = 15.48 %; "),
    # 2001 g > 8 x 250 g
    ('packaging_mass_g = 400.0', 'packaging_mass_g = 2001.0',
     "recipes.TEA: refused as non-compliant by design: packaging mass at most 8 x the tea's mass "
     "(packaging 2001 g (declared); limit 8 x 250 g = 2000 g; GB 23350-2021 Amendment 2"),
    ('tea_kind = "named"', 'tea_kind = "green"',
     "recipes.TEA.products[0].tea_kind: 'green' is not allowed (allowed: 'pressed', 'named', "
     "'substitute', 'other')"),
    ('pieces = 4\nkind = "other_food"', 'pieces = 4\nkind = "other_food"\ntea_kind = "other"',
     "recipes.ZONG.products[1].tea_kind: only for tea (this product is other_food); remove it"),
    ('materials.redwood = false', 'materials.redwood = "no"',
     "recipes.MOON.materials.redwood: 'no' is not true or false"),
    ('value_yuan = 40.0', 'value_yuan = -1.0',
     "recipes.ZONG.products[1].value_yuan: -1 is out of range"),
]


@pytest.mark.parametrize("old,new,expected", REFUSED, ids=[f"refused-{i}" for i in range(len(REFUSED))])
def test_refused_with_one_line(tmp_path, old, new, expected):
    assert old in MOONCAKE
    path = tmp_path / "recipes.toml"
    path.write_text(MOONCAKE.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_recipes(path)
    lines = str(info.value).splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{path}: {expected}"), lines[0]


def test_mooncakes_with_a_tea_tin_are_refused(tmp_path):
    text = MOONCAKE.replace('materials.redwood = false\n\n[[recipes.MOON',
                            'materials.redwood = false\nmixed_limit_basis = "largest"\n\n[[recipes.MOON', 1)
    text = text.replace('pieces = 4\n\n[recipes.ZONG]', 'pieces = 4\n\n[[recipes.MOON.products]]\n'
                        'name = "tea tin"\nnet_content = 50.0\nunit = "g"\nkind = "tea"\n\n[recipes.ZONG]', 1)
    path = tmp_path / "recipes.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_recipes(path)
    assert str(info.value) == (
        f"{path}: recipes.MOON: refused as non-compliant by design: mooncakes not packed with other "
        f"products (mooncakes packed with products[1] tea (tea tin); GB 23350-2021 Amendment 1 (in "
        f"force 2022-08-15), as press reports it)")
    # without mixed_limit_basis both problems are listed, one line each
    path.write_text(text.replace('mixed_limit_basis = "largest"\n', '', 1), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_recipes(path)
    assert len(info.value.errors) == 2 and "refused as non-compliant by design" in info.value.errors[1]


def test_zongzi_values_not_declared_load_and_are_not_checked(tmp_path):
    text = MOONCAKE.replace("value_yuan = 40.0\n", "")
    _, book = load(tmp_path, text)
    v = judge(book.by_sku("ZONG"), BoxFigures(300, 200, 150), None, options=book.options)
    assert "zongzi_with_cheaper" in v.to_json()["not_checked"]
