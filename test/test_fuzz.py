"""Property-based fuzzing (hypothesis), bounded so CI stays fast.

* The configuration loader, fed arbitrary YAML documents built from the schema's own
  names and from junk, either returns a fully validated parameter set or raises
  ParameterError (whose message names a parameter); nothing else escapes.
* The identifier's input handling, fed arbitrary sample streams (NaN/Inf, duplicated,
  reordered, jumping stamps), never raises and accounts for every sample.
"""
import math

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vbi_ros.identification import IdentifierConfig, SlidingIdentifier
from vbi_ros.params import ParameterError, load_parameter_file
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA

NAMES = [p.name for p in BRIDGE_SIM_SCHEMA]
scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.lists(st.integers(-5, 5), max_size=3))
keys = st.one_of(st.sampled_from(NAMES), st.text(min_size=1, max_size=10))


def nest(flat):
    tree = {}
    for name, value in flat.items():
        node = tree
        parts = name.split(".")
        for part in parts[:-1]:
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                break
            node = nxt
        else:
            node[parts[-1]] = value
    return tree


FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(st.dictionaries(keys, scalars, max_size=6))
def test_config_loader_accepts_or_refuses_clearly(tmp_path, flat):
    path = tmp_path / "fuzz.yaml"
    path.write_text(yaml.safe_dump({"bridge_sim": {"ros__parameters": nest(flat)}}))
    try:
        values = load_parameter_file(path, BRIDGE_SIM_SCHEMA)
    except ParameterError as exc:
        assert exc.name and exc.name in str(exc)
        return
    assert set(values) == set(NAMES)
    for p in BRIDGE_SIM_SCHEMA:
        assert p.check(values[p.name]) == values[p.name]


@FUZZ
@given(st.text(max_size=200))
def test_config_loader_survives_arbitrary_text(tmp_path, text):
    path = tmp_path / "fuzz.yaml"
    path.write_text(text)
    try:
        load_parameter_file(path, BRIDGE_SIM_SCHEMA)
    except ParameterError:
        pass


samples = st.lists(st.tuples(st.sampled_from(["next", "dup", "back", "jump_back", "gap", "nan_t"]),
                             st.one_of(st.floats(-50, 50), st.sampled_from([math.nan, math.inf, -math.inf]))),
                   min_size=1, max_size=400)


@settings(max_examples=60, deadline=None)
@given(samples)
def test_identifier_input_never_raises_and_counts_everything(stream):
    cfg = IdentifierConfig(window_length=0.2, hop=0.05, max_record_length=1.0)
    ident = SlidingIdentifier(cfg, 1000.0)
    t = 0.0
    for kind, value in stream:
        if kind == "next":
            t += 1e-3
        elif kind == "back":
            t -= 2e-3
        elif kind == "jump_back":
            t -= 5.0
        elif kind == "gap":
            t += 0.3
        stamp = math.nan if kind == "nan_t" else t
        ident.push(stamp, value)
    s = ident.stats
    assert s.received == len(stream)
    assert s.accepted + s.non_finite + s.out_of_order + s.duplicates == s.received
    assert ident.record_length <= int(1.0 * 1000) + 1
    est = ident.end_crossing()
    assert est is None or all(np.isfinite(est.frequencies))
