"""The one config schema mechanism: defaults, ranges, unknown keys, one line per problem."""
import pytest

from packscan.config.schema import ConfigError, Key, ListOf, MapOf, Section, load, validate

SCHEMA = Section({
    "plc": Section({"port": Key("int", 5020, "TCP port", lo=1, hi=65535),
                    "word_order": Key("str", "big", choices=("big", "little"))}, optional=True),
    "recipes": MapOf(Section({"index": Key("int", lo=0, hi=65535),
                              "size": Key("list[float]", [1.0, 2.0], length=2, lo=0)})),
    "cameras": ListOf(Section({"name": Key("str")}), min_count=1),
})


def test_defaults_filled():
    value, errors = validate({"cameras": [{"name": "a"}]}, SCHEMA, "f.toml")
    assert not errors
    assert value["plc"] == {"port": 5020, "word_order": "big"} and value["recipes"] == {}


def test_every_problem_reported_with_file_key_and_allowed():
    doc = {"plc": {"port": 0, "wordorder": "big"}, "recipes": {"a": {"size": [1.0]}},
           "cameras": []}
    _, errors = validate(doc, SCHEMA, "f.toml")
    text = "\n".join(errors)
    assert "f.toml: plc.port: 0 is out of range (allowed: int 1..65535)" in text
    assert "f.toml: plc.wordorder: unknown key (allowed: port, word_order)" in text
    assert "f.toml: recipes.a.index: missing" in text
    assert "f.toml: recipes.a.size: has 1 items" in text
    assert "f.toml: cameras: has 0 entries" in text


@pytest.mark.parametrize("value, fragment", [
    ({"port": "502"}, "is not a whole number"), ({"port": 1.5}, "is not a whole number"),
    ({"port": True}, "is not a whole number"), ({"word_order": "middle"}, "is not allowed"),
])
def test_type_errors(value, fragment):
    _, errors = validate({"plc": value, "cameras": [{"name": "a"}]}, SCHEMA, "f.toml")
    assert len(errors) == 1 and fragment in errors[0]


def test_load_reports_toml_syntax_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[plc\nport = 1\n")
    with pytest.raises(ConfigError, match="bad.toml: invalid TOML"):
        load(bad, SCHEMA)
    with pytest.raises(ConfigError, match="file not found"):
        load(tmp_path / "none.toml", SCHEMA)


def test_validating_a_validated_document_again_is_a_no_op():
    schema = Section({"a": Key("float", None, "optional", lo=0), "b": Key("int", 3)})
    first, errors = validate({}, schema, "f.toml")
    assert not errors and first == {"a": None, "b": 3}
    again, errors = validate(first, schema, "f.toml")
    assert not errors and again == first
