"""An experiment's output directory records its configuration; resuming it with another one is
refused, since the finished stages in it would be reused silently."""

from __future__ import annotations

import dataclasses
import json

import pytest

from nlgoals.experiments.stages import start_run
from nlgoals.experiments.tabletop import load_experiment


def test_a_run_resumes_with_its_own_configuration(tmp_path):
    exp = load_experiment("tiny")
    start_run(tmp_path / "run", exp)
    start_run(tmp_path / "run", exp)  # the same configuration: a resume
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved == json.loads(json.dumps(dataclasses.asdict(exp)))


def test_another_configuration_is_refused_naming_the_fields_that_differ(tmp_path):
    start_run(tmp_path / "run", load_experiment("tiny"))
    before = (tmp_path / "run" / "config.json").read_text()
    other = load_experiment("tiny", overrides={"backbone": {"pretrain": {"epochs": 7}}, "train": {"epochs": 5}})
    with pytest.raises(ValueError, match=r"backbone\.pretrain\.epochs, train\.epochs\).*new --out"):
        start_run(tmp_path / "run", other)
    assert (tmp_path / "run" / "config.json").read_text() == before  # the record is left as it was


def test_a_field_missing_from_an_older_record_counts_as_a_difference(tmp_path):
    exp = load_experiment("tiny")
    start_run(tmp_path / "run", exp)
    path = tmp_path / "run" / "config.json"
    old = json.loads(path.read_text())
    del old["backbone"]["pretrain"]["holdout"]
    path.write_text(json.dumps(old))
    with pytest.raises(ValueError, match=r"backbone\.pretrain\.holdout"):
        start_run(tmp_path / "run", exp)
