"""The recipes file: the shipped example, and malformed files each with its one-line error."""
from __future__ import annotations

from pathlib import Path

import pytest

from packscan.compliance import BoxFigures, BoxUncertainty, judge
from packscan.config.recipes import load_recipes, verdict_json
from packscan.config.schema import ConfigError
from packscan.errors import PackscanError

REPO = Path(__file__).resolve().parents[3]
SHIPPED = REPO / "config" / "recipes.toml"

BASE = """\
format = "packscan-recipes/1"
[settings]
guard_band = true

[recipes.TEA]
index = 1
edition = "2021"
category = "tea"
layers = 2
size_mm.length = [100.0, 300.0]

[[recipes.TEA.products]]
net_content = 250.0
unit = "g"

[recipes.OLD]
index = 2
edition = "2009"
category = "pastry"
layers = 2

[[recipes.OLD.products]]
net_content = 60.0
unit = "g"
pieces = 6
"""


def write(tmp_path, text, name="recipes.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_shipped_recipes_load_and_judge():
    book = load_recipes(SHIPPED)
    assert len(book.recipes) >= 8
    editions = {r.edition for r in book.recipes.values()}
    categories = {r.category for r in book.recipes.values()}
    assert editions == {"2009", "2021"}
    assert {"grain", "mooncake", "zongzi"} <= categories
    assert any(len(r.products) > 1 for r in book.recipes.values())  # a mixed package
    for r in book.recipes.values():
        v = judge(r, BoxFigures(220, 160, 90), BoxUncertainty(0.5, 0.5, 0.5), options=book.options)
        assert v.result in ("pass", "fail", "indeterminate", "invalid")
    assert book.by_index(3).sku == "MOONCAKE-4x100"
    assert book.by_index(999) is None


def test_lookup_by_sku_and_index(tmp_path):
    book = load_recipes(write(tmp_path, BASE))
    assert book.by_sku("TEA").index == 1 and book.by_index(2).sku == "OLD"
    assert book.options.guard_band is True and book.options.mm3_per_g == 1000.0
    with pytest.raises(PackscanError, match=r"recipes\.NOPE: no such recipe \(known: TEA, OLD\)"):
        book.by_sku("NOPE")


MALFORMED = [  # (replace this, with this) in BASE -> the expected error line after "FILE: "
    ('layers = 2\nsize_mm', 'layers = 2\ncolour = "red"\nsize_mm',
     "recipes.TEA.colour: unknown key (allowed: index, name, edition, category, layers, "
     "mixed_limit_basis, notes, price_yuan, packaging_cost_yuan, packaging_mass_g, materials, "
     "limits, size_mm, products)"),
    ('edition = "2021"', 'edition = "2015"',
     "recipes.TEA.edition: '2015' is not allowed (allowed: '2009', '2021')"),
    ('index = 1\n', '',
     "recipes.TEA.index: missing (allowed: int 0..65535)"),
    ('index = 2', 'index = 1',
     "recipes.OLD.index: 1 is already used by recipes.TEA (indices must be unique)"),
    ('category = "tea"', 'category = "other_food"',
     "recipes.TEA.products[0].k: missing: state k from GB 23350-2021 Appendix A "
     "(confirmed table: tea 13, candy 10, mooncake 7, zongzi 5)"),
    ('unit = "g"\n\n[recipes.OLD]', 'unit = "g"\n[[recipes.TEA.products]]\nnet_content = 5.0\n'
     'unit = "g"\nkind = "candy"\n\n[recipes.OLD]',
     "recipes.TEA.mixed_limit_basis: missing for a mixed package: the project has no confirmed "
     "rule for which piece's net content selects the limit (allowed: 'largest', 'smallest')"),
    ('pieces = 6', 'pieces = 6\nk = 0.6',
     "recipes.OLD.products[0].k: not used by the 2009 edition (k = 0.6 by eq. (1)); remove it"),
    ('pieces = 6', 'pieces = 6\ntea_kind = "other"',
     "recipes.OLD.products[0].tea_kind: not used by the 2009 edition (k = 0.6 by eq. (1)); remove it"),
    ('unit = "g"\n\n[recipes.OLD]', 'unit = "g"\nv0_mm3 = 5.0\n\n[recipes.OLD]',
     "recipes.TEA.products[0].v0_mm3: not used by the 2021 edition (V0 comes from the declared "
     "net content); remove it"),
    ('category = "pastry"', 'category = "tea"',
     "recipes.OLD.category: 'tea' is not a category of the 2009 edition (allowed: "
     "alcoholic_drink, pastry, grain, health_food, cosmetics, other_food)"),
    ('[100.0, 300.0]', '[300.0, 100.0]',
     "recipes.TEA.size_mm.length: min 300 > max 100"),
    ('[100.0, 300.0]', '[100.0]',
     "recipes.TEA.size_mm.length: has 1 items (allowed: list[float] 0..inf length 2)"),
    ('unit = "g"\n\n[recipes.OLD]', 'unit = "oz"\n\n[recipes.OLD]',
     "recipes.TEA.products[0].unit: 'oz' is not allowed (allowed: 'g', 'kg', 'mL', 'L')"),
    ('pieces = 6', 'pieces = 0',
     "recipes.OLD.products[0].pieces: 0 is out of range (allowed: int 1..100000)"),
    ('net_content = 60.0', 'net_content = -60.0',
     "recipes.OLD.products[0].net_content: -60 is out of range (allowed: float 1e-09..inf)"),
    ('layers = 2\nsize_mm', 'layers = "two"\nsize_mm',
     "recipes.TEA.layers: 'two' is not a whole number (allowed: int 1..50)"),
    ('guard_band = true', 'guard_band = "yes"',
     "settings.guard_band: 'yes' is not true or false"),
    ('[[recipes.OLD.products]]\nnet_content = 60.0\nunit = "g"\npieces = 6\n', '',
     "recipes.OLD.products: missing (needs at least 1 entries)"),
    ('index = 1', 'index = 1 1',
     "invalid TOML: "),
]


@pytest.mark.parametrize("old,new,expected", MALFORMED, ids=[m[2].split(":")[0] + f"-{i}"
                                                            for i, m in enumerate(MALFORMED)])
def test_malformed_recipes(tmp_path, old, new, expected):
    assert old in BASE
    path = write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(ConfigError) as info:
        load_recipes(path)
    lines = str(info.value).splitlines()
    assert len(lines) == 1, lines          # exactly one problem, on one line
    assert lines[0].startswith(f"{path}: {expected}"), lines[0]


def test_sku_name_must_be_a_bare_key(tmp_path):
    path = write(tmp_path, BASE.replace("recipes.OLD", 'recipes."OLD ONE"'))
    with pytest.raises(ConfigError) as info:
        load_recipes(path)
    assert str(info.value) == f"{path}: recipes.OLD ONE: name must match [A-Za-z0-9_-]+"


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.toml: file not found$"):
        load_recipes(tmp_path / "nope.toml")


def test_every_problem_is_listed(tmp_path):
    text = BASE.replace('edition = "2021"', 'edition = "2015"').replace("pieces = 6", "pieces = 0")
    with pytest.raises(ConfigError) as info:
        load_recipes(write(tmp_path, text))
    assert len(info.value.errors) == 2


MEASUREMENT = {
    "format": "packscan-measurement/1", "points": 1000,
    "box": {"length": 250.0, "width": 180.0, "height": 100.0, "volume": 4.5e6,
            "yaw_deg": 3.0, "center": [0, 0, 50]},
    "volume": 4.4e6,
    "uncertainty": {"length": 1.0, "width": 1.0, "height": 1.0, "volume": 40000.0},
}


def test_verdict_json_for_a_measurement(tmp_path):
    path = write(tmp_path, BASE)
    v = verdict_json(MEASUREMENT, str(path), "TEA")
    assert v["standard"] == "GB 23350-2021" and v["edition"] == "2021"
    assert v["result"] == "pass" and v["plc_verdict"] == 1 and v["plc_reasons"] == 0
    assert v["void_ratio"] == pytest.approx(27.777778, abs=1e-6)
    assert v["limit"] == 30.0 and v["uncertainty"] == pytest.approx(1.412346, abs=1e-6)
    assert v["plot_ratio"] == pytest.approx(250000 / 4.5e6 * 100, abs=1e-6)
    assert v["layers"]["ok"] and v["size_check"]["ok"]
    assert v["recipe_index"] == 1


def test_verdict_json_without_uncertainty_says_so(tmp_path):
    m = {k: v for k, v in MEASUREMENT.items() if k != "uncertainty"}
    v = verdict_json(m, str(write(tmp_path, BASE)), "TEA")
    assert v["result"] == "indeterminate" and v["reasons"] == ["uncertainty_unknown"]
    off = write(tmp_path, BASE.replace("guard_band = true", "guard_band = false"), "off.toml")
    assert verdict_json(m, str(off), "TEA")["result"] == "pass"


def test_verdict_json_no_object(tmp_path):
    m = {"format": "packscan-measurement/1", "points": 0, "box": None}
    v = verdict_json(m, str(write(tmp_path, BASE)), "TEA")
    assert v["plc_verdict"] == 4 and v["reasons"] == ["object_not_found"]


def test_verdict_json_malformed_measurement(tmp_path):
    m = dict(MEASUREMENT, box={"length": "long", "width": 1.0, "height": 1.0})
    with pytest.raises(PackscanError, match=r"^measurement: box\.length: 'long' is not a finite number$"):
        verdict_json(m, str(write(tmp_path, BASE)), "TEA")
