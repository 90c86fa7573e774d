"""Fuzzed bad input: every malformed config is a one-line ConfigError (CLI: exit 2), never a traceback.

The number of inputs tried is printed (run with -s): 600 mutated configs + 300 raw texts + CLI samples.
"""
import math

import yaml
from hypothesis import HealthCheck, given, settings, strategies as st
from typer.testing import CliRunner

from segdrop.inputs.sweep import expand
from segdrop.cli.app import app
from segdrop.inputs.sweep import parse_sweep
from segdrop.inputs.schema import Case, Numerics
from segdrop.errors import ConfigError

BASE = {"name": "fuzz", "case": {"N0": 20, "eps": 0.04, "chi": 1 / 3, "Re_d": 10, "beta": 0.5, "population": "two_kinds"},
        "numerics": {"t_end": 1.0, "output_every": 0.1}, "sweep": {"Re_d": [10, 58]}, "seeds": 2}

junk = st.one_of(
    st.none(), st.booleans(), st.text(max_size=12), st.just(float("nan")), st.just(float("inf")), st.just(-math.inf),
    st.integers(-10**12, 10**12), st.floats(allow_nan=False, width=64), st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2), st.just("../../etc/passwd"), st.just("/tmp/x"),
)

FIELDS = ([("case", k) for k in Case.model_fields] + [("numerics", k) for k in Numerics.model_fields]
          + [(k,) for k in ("name", "seeds", "sweep", "zip", "case", "numerics")])

counter = {"configs": 0, "texts": 0}


def deep(depth):
    value = 1
    for _ in range(depth):
        value = {"a": value}
    return value


@st.composite
def mutated(draw):
    config = yaml.safe_load(yaml.safe_dump(BASE))
    for _ in range(draw(st.integers(1, 3))):
        action = draw(st.sampled_from(["replace", "delete", "unknown", "deep", "sweep"]))
        path = draw(st.sampled_from(FIELDS))
        parent = config
        for part in path[:-1]:
            parent = parent.setdefault(part, {}) if isinstance(parent, dict) else {}
        if not isinstance(parent, dict):
            continue
        if action == "replace":
            parent[path[-1]] = draw(junk)
        elif action == "delete":
            parent.pop(path[-1], None)
        elif action == "unknown":
            parent[draw(st.text(min_size=1, max_size=8))] = draw(junk)
        elif action == "deep":
            parent[path[-1]] = deep(draw(st.integers(50, 400)))
        else:
            config["sweep"] = {draw(st.sampled_from(["beta", "N0", "numerics.dt", "eps", "nope"])): draw(st.lists(junk, max_size=3))}
    return config


def check(text):
    try:
        expand(parse_sweep(text, source="fuzz.yaml"))
    except ConfigError as exc:
        message = str(exc)
        assert message and "\n" not in message and message.startswith("fuzz.yaml")


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(config=mutated())
def test_mutated_configs_fail_cleanly(config):
    counter["configs"] += 1
    try:
        text = yaml.safe_dump(config)
    except (yaml.YAMLError, RecursionError):
        return
    check(text)


@settings(max_examples=300, deadline=None)
@given(text=st.one_of(st.text(max_size=200), st.binary(max_size=200).map(lambda b: b.decode("latin-1")),
                      st.just("name: x\ncase: " + "[" * 2000), st.just("a: &a [*a]"), st.just("name: !!python/object:os.system x")))
def test_raw_text_fails_cleanly(text):
    counter["texts"] += 1
    check(text)


def test_cli_samples_exit_2_and_write_nothing(tmp_path):
    runner = CliRunner()
    samples = ["name: x\ncase: {N0: .nan}\n", "name: x\ncase: {eps: '0.04'}\n", "name: x\nnumerics: {t_end: -1}\n",
               "name: x\ncase: {N0: 100000, eps: 0.4}\n", "name: x\nsweep: {beta: [0.1, 2.0]}\ncase: {N0: 20}\n",
               "name: x\ncase:\n" + "  " * 1 + "a:\n" * 1 + "    b: 1\n", "\x00\x01", "name: [1, 2]\n",
               "name: x\nseeds: true\n", "name: x\ncase:\n  initial:\n    positions: /etc/passwd\n  N0: 1\n"]
    runs = tmp_path / "runs"
    for text in samples:
        path = tmp_path / "bad.yaml"
        path.write_text(text)
        result = runner.invoke(app, ["run", str(path), "--runs-dir", str(runs)])
        assert result.exit_code == 2, (text, result.output)
        assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.output
        assert not runs.exists() or not any(runs.rglob("*"))
    print(f"\nfuzzed bad inputs tried: {counter['configs']} mutated configs, {counter['texts']} raw texts, "
          f"{len(samples)} CLI samples")
