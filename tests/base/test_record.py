"""The result record: round trips, older files, the published JSON schema."""

from __future__ import annotations

import json

import pytest

from tactile_nlp.base import record
from tactile_nlp.base.record import COLUMNS, Result


def test_round_trip_keeps_every_key_in_order(make_record):
    r = make_record()
    d = json.loads(json.dumps(r.to_dict()))
    assert list(d)[:3] == ["problem", "source", "mode"] and d["version"] == record.RECORD_VERSION
    assert "sweep" not in d and "load_s" not in d["time"]  # optional and absent: left out
    assert Result.from_dict(d) == r
    assert Result.from_dict(d).stages[0].status == "Maximum_Iterations_Exceeded"


def test_an_older_file_without_version_or_optional_keys_reads(make_record):
    d = make_record().to_dict()
    del d["version"]
    old = Result.from_dict(d)
    assert old.version == 0 and old.sweep is None and old.time.load_s is None
    with_sweep = Result.from_dict({**d, "sweep": {"case_id": "x"}})
    assert with_sweep.sweep == {"case_id": "x"}


def test_columns_read_the_record(make_record):
    r = make_record()
    values = {c.name: c.get(r) for c in COLUMNS}
    assert values["G_mm"] == 0.04 and values["resnorm"] == 4.5
    assert values["time_s"] == pytest.approx(0.1 + 0.01 + 0.2)
    assert values["iterations"] == 12


def test_committed_schema_is_current():
    assert record.SCHEMA_PATH.read_text() == record.schema_text(), (
        "run `python -m tactile_nlp.base.record` to regenerate tactile_nlp/base/result.schema.json")


def test_schema_accepts_a_record_and_rejects_a_wrong_type(make_record):
    jsonschema = pytest.importorskip("jsonschema")
    schema = record.json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    v = jsonschema.Draft202012Validator(schema)
    d = json.loads(json.dumps(make_record().to_dict()))
    assert not list(v.iter_errors(d))
    d["iterations"] = "twelve"
    assert [e.path[-1] for e in v.iter_errors(d)] == ["iterations"]
    del d["status"]
    assert any("status" in e.message for e in v.iter_errors(d))
