"""The daemon's layers (tests/layers.py): no module imports a layer above its own, no
modules import each other in a circle, and the README shows the picture of today's tree."""
from pathlib import Path

from tests import layers

README = Path(__file__).resolve().parents[2] / "README.md"


def test_no_module_imports_a_layer_above_its_own():
    assert layers.upward_imports(layers.import_graph()) == []


def test_no_import_circles():
    assert layers.import_cycles(layers.import_graph()) == []


def test_every_module_has_a_layer():
    for module in layers.import_graph():
        layers.layer_of(module)  # KeyError names the module


def test_the_checks_see_an_upward_import_and_a_circle():
    graph = {"packscan.measure.box": {"packscan.station.cycle"},
             "packscan.station.cycle": {"packscan.station.line"},
             "packscan.station.line": {"packscan.station.cycle"}}
    assert layers.upward_imports(graph) == [
        "packscan.measure.box (core) -> packscan.station.cycle (station)"]
    assert layers.import_cycles(graph) == [["packscan.station.cycle", "packscan.station.line"]]


def test_the_readme_shows_todays_layers():
    assert layers.picture() in README.read_text(), \
        "README.md: the layer picture is out of date: paste `python -m tests.layers`"
