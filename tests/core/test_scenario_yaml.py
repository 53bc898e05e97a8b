"""Scenario YAML read in one pass over the parser's events: the values and errors of PyYAML's loader.

``load_yaml_text`` builds plain documents (mappings, sequences, untagged scalars) itself and hands
everything else (anchors, tags, merge keys, complex or duplicate keys, several documents, errors) to
PyYAML's safe constructor. These tests compare the two on documents of every kind, type for type.
"""

import math
import random
import re

import numpy as np
import pytest
import yaml

from pedsimkit import _inputs
from pedsimkit._inputs import load_yaml_text
from pedsimkit.core.scenario_file import parse_scenario
from pedsimkit.errors import ConfigError, ScenarioError


def pyyaml(text):
    """What PyYAML's own strict safe loader returns."""
    return yaml.load(text, Loader=_inputs._StrictLoader)


def same(a, b):
    """Equal with the same types all the way down (1 != 1.0 != True here), NaN equal to NaN."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return len(a) == len(b) and all(same(ka, kb) and same(a[ka], b[kb]) for ka, kb in zip(a, b, strict=True))
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and math.isnan(a):
        return math.isnan(b)
    return a == b


PLAIN = [
    "a: 1\nb: 1.5\nc: -2.0e-3\nd: 1e5\ne: 1.0e+5\nf: .inf\ng: -.Inf\nh: .NaN\ni: 1:30\nj: 0x1F\nk: 010\n",
    "l: 1_000\nm: 0b101\nn: -0.0\no: +1.\np: .5\nq: 00\nr: -0\ns: +12\nt: 1_0.5\nu: 190:20:30.15\nv: 0o17\n",
    "x: [yes, no, on, Off, true, False, ~, null, Null, '', \"1.0\", '1', 2001-12-14, 2001-12-14t21:59:43.10-05:00]\n",
    "",
    "# a comment only\n",
    "---\n",
    "~",
    "[]",
    "{}",
    "- - - a\n  - b\n",
    "1.0: x\n'1.0': y\n2: z\n",
    'a: |\n  text\n  more\nb: >\n  folded\n  line\nc: "esc\\taped \\u00e9"\n',
    "? c\n",
    "x: \n",
    "dt: 0.1\npedestrians:\n- {position: [0, 0], goal: [1.5, 2], behavior: sfm, on_goal: new_goal}\n",
]


@pytest.mark.parametrize("text", PLAIN)
def test_plain_documents_are_built_from_events_with_pyyaml_values(text):
    built = _inputs._build_plain(text, 64)  # raises _NotPlain if it left the document to PyYAML
    assert same(built, pyyaml(text))
    assert same(load_yaml_text(text, "s.yaml"), pyyaml(text))


OTHER = [
    "- !!str 1\n- ! 1\n- !!binary aGVsbG8=\n",  # tags
    "a: &x [1, 2]\nb: *x\n",  # anchor, alias
    "base: &b {x: 1}\nd:\n  <<: *b\n  y: 2\n",  # merge key
    "? [a, b]\n: c\n",  # a sequence as a key (PyYAML: unhashable)
    "--- 1\n--- 2\n",  # two documents
    "a: =\n",  # the value tag, which the safe loader cannot construct
    "a: !!int x\n",
    "!!set {a, b}",
]


@pytest.mark.parametrize("text", OTHER)
def test_anything_else_is_left_to_pyyaml(text):
    with pytest.raises(_inputs._NotPlain):
        _inputs._build_plain(text, 64)
    try:
        expected = pyyaml(text)
    except yaml.YAMLError:
        with pytest.raises(ConfigError, match=r"s\.yaml: invalid YAML"):
            load_yaml_text(text, "s.yaml")
    except ValueError as exc:  # PyYAML's int constructor on '!!int x': one line, not a traceback
        with pytest.raises(ConfigError, match=re.escape(f"s.yaml: invalid YAML: {exc}")):
            load_yaml_text(text, "s.yaml")
    else:
        assert same(load_yaml_text(text, "s.yaml"), expected)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "pedestrians: []\ndt: 0.1\ndt: 0.2\n",
            "s.yaml: invalid YAML at line 3: duplicate key 'dt' (the last would win silently)",
        ),
        ("{1: a, true: b}", "s.yaml: invalid YAML at line 1: duplicate key True (the last would win silently)"),
        (
            "a: 1\nb:\n  - {c: 1, c: 2}\n",
            "s.yaml: invalid YAML at line 3: duplicate key 'c' (the last would win silently)",
        ),
        ("a: " + "[" * 65 + "]" * 65 + "\n", "s.yaml: nested deeper than 64 levels at line 1"),
        ("a: [1, 2\n", "s.yaml: invalid YAML at line 2: expected ',' or ']', but got '<stream end>'"),
        ("a: b: c\n", "s.yaml: invalid YAML at line 1: mapping values are not allowed here"),
        ("a: 1\ndt: 2001-13-45\n", "s.yaml: invalid YAML at line 2: '2001-13-45': month must be in 1..12"),
        ("dt: !!float x\n", "s.yaml: invalid YAML: could not convert string to float: 'x'"),
    ],
)
def test_errors_keep_their_messages(text, message):
    with pytest.raises(ConfigError) as caught:
        load_yaml_text(text, "s.yaml")
    assert str(caught.value) == message


def test_nesting_limit_counts_as_before():
    at_limit = "a: " + "[" * 63 + "]" * 63 + "\n"  # 64 levels with the top mapping
    assert same(load_yaml_text(at_limit, "s.yaml"), pyyaml(at_limit))
    with pytest.raises(ConfigError, match="nested deeper than 64 levels at line 1"):
        load_yaml_text("a: " + "[" * 64 + "]" * 64 + "\n", "s.yaml")


_WORDS = """0 -1 +7 010 0x1f 1_000 3.25 -0.5e-3 1e5 1.0e+5 .5 1. .inf -.inf .nan 1:20 yes No ON off true FALSE
null ~ abc 2001-12-14 é - 'q' #x = <<x !x &x *x 0.3 148.42052554495748"""
TOKENS = [*_WORDS.split(), "", "a b", "2002-12-14 21:59:43.10 -5"]
"""Plain scalars of every implicit type of YAML 1.1, and strings that look like them."""


def random_value(rng, depth):
    kind = rng.random()
    if depth > 3 or kind < 0.55:
        token = rng.choice(TOKENS)
        return rng.choice([token, float(rng.uniform(-1e3, 1e3)), rng.randint(-5, 5), rng.random() < 0.5, None])
    if kind < 0.8:
        return [random_value(rng, depth + 1) for _ in range(rng.randint(0, 4))]
    return {rng.choice(TOKENS[:30]) + str(i): random_value(rng, depth + 1) for i in range(rng.randint(0, 4))}


@pytest.mark.parametrize("style", [False, True, None])
def test_random_documents_match_pyyaml(style):
    rng = random.Random(13)
    built = 0
    for _ in range(300):
        value = random_value(rng, 0)
        text = yaml.safe_dump(value, default_flow_style=style, allow_unicode=rng.random() < 0.5)
        # Also as the tokens stand, unquoted, where the dump quoted them: plain scalars of every kind.
        raw = "\n".join(f"k{i}: {t}" for i, t in enumerate(rng.sample(TOKENS, 8)) if not t.startswith(("*", "&", "!")))
        for doc in (text, raw):
            try:
                expected = pyyaml(doc)
            except Exception as exc:  # whatever PyYAML raises, load_yaml_text raises too
                with pytest.raises((ConfigError, type(exc))):
                    load_yaml_text(doc, "s.yaml")
                continue
            assert same(load_yaml_text(doc, "s.yaml"), expected), doc
            try:
                _inputs._build_plain(doc, 64)
                built += 1
            except _inputs._NotPlain:
                pass
    assert built > 400  # most took the one-pass builder, so the comparison tested it


def test_a_long_pedestrian_list_gives_the_same_scene():
    rng = np.random.default_rng(4)
    listed = [
        {"position": [float(x), float(y)], "goal": [float(-x), float(-y)], "behavior": "sfm", "radius": 0.3}
        for x, y in (
            np.stack(np.meshgrid(np.arange(45), np.arange(45)), -1).reshape(-1, 2) * 1.5
            + rng.uniform(-0.1, 0.1, (2025, 2))
        )
    ]
    text = yaml.safe_dump({"dt": 0.1, "pedestrians": listed, "behaviors": {"sfm": {"force_tolerance": 0.0}}})
    ours, dt = parse_scenario(load_yaml_text(text, "big.yaml", ScenarioError), "big.yaml")
    theirs, dt_theirs = parse_scenario(pyyaml(text), "big.yaml")
    assert dt == dt_theirs == 0.1
    assert ours.pedestrians == theirs.pedestrians and len(ours.pedestrians) == 2025
    assert ours.behavior_params == theirs.behavior_params
    bad = text.replace("radius: 0.3", "radius: -0.3", 1)  # the first pedestrian's, named as before
    with pytest.raises(ScenarioError, match=r"big.yaml: pedestrians\[0\]\.radius: "):
        parse_scenario(load_yaml_text(bad, "big.yaml", ScenarioError), "big.yaml")
