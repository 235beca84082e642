"""The config loader under random input (hypothesis): mutations of config/sim.toml (a
key's value replaced by any TOML value, lines dropped, doubled or cut, bytes of junk) and
random TOML documents built from the schema's own section and key names. Each load
either succeeds or raises ConfigError whose every problem is one line naming the file —
never another exception, never a traceback."""
import math
import re
import string
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from packscan.config.appliance import appliance_schema
from packscan.config.schema import ConfigError, Section
from packscan.station.build import load_config
from tests.system.simline import ROOT, SIM_TOML, set_key

BASE = SIM_TOML.read_text()
for _key, _value in (("trigger_board.program", '"/nonexistent/board"'),
                     ("recipes.file", f'"{ROOT / "config" / "recipes.toml"}"'),
                     ("storage.data_dir", '"data"')):
    BASE = set_key(BASE, *_key.rsplit(".", 1), _value)
LINES = BASE.splitlines()
HEADERS = [i for i, line in enumerate(LINES) if line.lstrip().startswith("[")]
VALUE_LINES = [i for i, line in enumerate(LINES)
               if "=" in line and not line.lstrip().startswith(("#", "["))]


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f'"{k}" = {toml_value(v)}' for k, v in value.items()) + "}"
    raise TypeError(type(value))


scalars = (st.booleans() | st.integers(-2**63, 2**63 - 1) | st.floats()
           | st.text(string.printable, max_size=12))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(string.ascii_lowercase, min_size=1, max_size=6),
                                        inner, max_size=3), max_leaves=6)


def load_text(text: str):
    """Load ``text`` as a config file; returns None or the ConfigError's lines."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.toml"
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        try:
            load_config(str(path))
            return None
        except ConfigError as err:
            assert err.errors, "a ConfigError without a problem"
            for line in err.errors:
                # names the file: this one, or the recipes file it points to (a
                # mutation may have changed that path)
                assert "\n" not in line, line
                assert line.startswith(str(path.parent)) or re.match(r"\S+\.toml: ", line), line
            return err.errors


mutation = st.one_of(
    st.tuples(st.just("value"), st.sampled_from(VALUE_LINES), values),
    st.tuples(st.just("drop"), st.sampled_from(range(len(LINES))), st.none()),
    st.tuples(st.just("double"), st.sampled_from(range(len(LINES))), st.none()),
    st.tuples(st.just("section"), st.sampled_from(HEADERS), st.none()),
    st.tuples(st.just("truncate"), st.sampled_from(range(len(LINES))), st.none()),
    st.tuples(st.just("cut"), st.sampled_from(range(len(LINES))), st.integers(0, 40)),
    st.tuples(st.just("junk"), st.sampled_from(range(len(LINES))),
              st.text(string.printable + "\x00\u00e9\u4e2d", min_size=1, max_size=10)),
)


def mutate(lines: list[str], op, at: int, arg) -> list[str]:
    out = list(lines)
    if op == "value":
        out[at] = out[at].split("=", 1)[0] + "= " + toml_value(arg)
    elif op == "drop":
        del out[at]
    elif op == "section":  # the table and its keys deleted
        end = next((i for i in range(at + 1, len(out)) if out[i].lstrip().startswith("[")),
                   len(out))
        del out[at:end]
    elif op == "truncate":  # an editor that crashed while saving
        del out[at:]
    elif op == "double":
        out.insert(at, out[at])
    elif op == "cut":
        out[at] = out[at][:arg]
    else:
        out[at] = out[at][: len(out[at]) // 2] + arg + out[at][len(out[at]) // 2:]
    return out


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(mutation, min_size=1, max_size=4))
def test_mutated_sim_config_loads_or_gives_one_line_errors(mutations):
    lines = LINES
    for op, at, arg in mutations:
        if not lines:
            break
        lines = mutate(lines, op, min(at, len(lines) - 1), arg)
    load_text("\n".join(lines) + "\n")


def _names(section: Section) -> list[tuple[str, list[str]]]:
    return [(name, list(node.keys)) for name, node in section.keys.items()
            if isinstance(node, Section)]


SECTIONS = _names(appliance_schema())


@st.composite
def documents(draw):
    lines = []
    for name, keys in draw(st.lists(st.sampled_from(SECTIONS), max_size=5, unique_by=lambda s: s[0])):
        lines.append(f"[{name}]")
        for key in draw(st.lists(st.sampled_from(keys + ["unknown_key"]), max_size=4, unique=True)):
            lines.append(f"{key} = {toml_value(draw(values))}")
    return "\n".join(lines) + "\n"


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents())
def test_random_documents_load_or_give_one_line_errors(text):
    load_text(text)


def test_the_unmutated_base_loads():
    assert load_text(BASE) is None or all("board" in e or "program" in e for e in load_text(BASE))


def test_a_simulated_config_without_its_sim_section_is_one_clear_error():
    text = '[appliance]\nsimulated = true\n[projector]\nkind = "sim"\n[[cameras]]\nkind = "sim"\n'
    errors = load_text(text)
    assert errors and any("sim: missing section" in e for e in errors)
