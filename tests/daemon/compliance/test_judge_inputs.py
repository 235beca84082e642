"""`packscan judge` with the amended standard's inputs: tea kind, gross mass, price,
packaging cost and mass, materials; the enforcement case on the shipped recipe."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from packscan.cli import main
from packscan.compliance.codes import Reason

SHIPPED = str(Path(__file__).resolve().parents[3] / "config" / "recipes.toml")


def judge(capsys, *argv):
    code = main(["judge", *argv, "--recipes", SHIPPED])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code == 0 else None), err


def by_name(verdict):
    return {r["name"]: r for r in verdict["requirements"]}


def test_enforcement_case_on_the_shipped_recipe(capsys):
    """MOONCAKE-8x120 at 430 x 330 x 70 mm: X = (9933 - 7 x 960) / 9933 = 32.3 % > 30 %."""
    code, v, _ = judge(capsys, "--sku", "MOONCAKE-8x120", "--length", "430", "--width", "330",
                       "--height", "70", "--no-guard-band")
    assert code == 0 and round(v["void_ratio"], 1) == 32.3 and v["limit"] == 30.0
    assert v["result"] == "fail" and v["plc_reasons"] == int(Reason.VOID_RATIO_OVER_LIMIT)


def test_tea_kind_and_gross_mass(capsys):
    """TEA-GIFT-250 as a named tea (k 20): 250 x 180 x 100 mm = 4 500 000 mm³,
    X = (4 500 000 - 5 000 000) / 4 500 000 = -11.1 %; weighed 2300 g: packaging
    2300 - 250 = 2050 g > 8 x 250 = 2000 g (2050 - 0.5 > 2000): fail, bit 8 only."""
    code, v, _ = judge(capsys, "--sku", "TEA-GIFT-250", "--length", "250", "--width", "180",
                       "--height", "100", "--uncertainty", "0.5", "--tea-kind", "named",
                       "--gross-mass", "2300")
    assert code == 0
    assert v["figures"]["products"][0]["k"] == 20.0
    assert v["void_ratio"] == pytest.approx(-500_000 / 4_500_000 * 100, abs=1e-6)
    mass = by_name(v)["packaging_mass"]
    assert mass["status"] == "fail" and mass["figure"] == 2050.0 and mass["limit"] == 2000.0
    assert v["result"] == "fail" and v["plc_reasons"] == int(Reason.OTHER_REQUIREMENT)


def test_price_cost_and_materials_given_for_one_package(capsys):
    """MOONCAKE-4x100 at 200 x 200 x 100 (X = 30 %, plain): price 120, cost 20 yuan:
    20 / 120 = 16.7 % > 15 %; gold leaf: both fail, bit 8."""
    code, v, _ = judge(capsys, "--sku", "MOONCAKE-4x100", "--length", "200", "--width", "200",
                       "--height", "100", "--no-guard-band", "--price", "120",
                       "--packaging-cost", "20", "--materials", "precious_metal")
    r = by_name(v)
    assert code == 0 and r["void_ratio"]["status"] == "pass"
    assert r["packaging_cost"]["status"] == "fail"
    assert r["packaging_cost"]["figure"] == pytest.approx(20 / 120 * 100, abs=1e-6)
    assert r["materials"]["status"] == "fail" and r["materials"]["figure"] == "precious metal"
    assert v["reasons"] == ["packaging_cost_over_limit", "restricted_material"]
    assert v["plc_reasons"] == int(Reason.OTHER_REQUIREMENT)
    code, v, _ = judge(capsys, "--sku", "MOONCAKE-4x100", "--length", "200", "--width", "200",
                       "--height", "100", "--no-guard-band", "--materials", "none")
    assert by_name(v)["materials"]["status"] == "pass" and v["result"] == "pass"


@pytest.mark.parametrize("argv,message", [
    (["--sku", "MOONCAKE-4x100", "--tea-kind", "named"], "judge: --tea-kind: recipe MOONCAKE-4x100 holds no 2021 tea"),
    (["--sku", "TEA-GIFT-250", "--materials", "gold"], "judge: --materials: 'gold' is not allowed"),
    (["--sku", "TEA-GIFT-250", "--gross-mass", "-5"], "judge: --gross-mass: -5 must be > 0 g"),
    (["--sku", "TEA-GIFT-250", "--price", "0"], "judge: --price: 0 must be > 0 yuan"),
    (["--sku", "TEA-GIFT-250", "--packaging-mass", "x"], "judge: --packaging-mass: 'x' is not a number"),
])
def test_new_inputs_errors_are_one_line(capsys, argv, message):
    code, _, err = judge(capsys, *argv, "--length", "200", "--width", "150", "--height", "100")
    assert code == 2 and err.count("\n") == 1 and message in err, err
