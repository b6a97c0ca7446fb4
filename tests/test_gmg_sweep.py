"""``nlgoals reproduce gmg-sweep`` at the ``tiny`` scale: every stage and output, one process and two
local Ray workers giving the same ``results.json``, cells resuming one by one, the verdict's test,
and bad sweeps refused before any stage runs."""

from __future__ import annotations

import json

import pytest

from nlgoals.experiments.gmg_sweep import (
    BASELINES,
    CONDITIONINGS,
    cell_summary,
    default_pairs,
    load_sweep,
    position_inversions,
    reproduce_sweep,
    seed_verdict,
)

pytestmark = pytest.mark.xdist_group("gmg-sweep-tiny")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny sweep in one process, and its results.json."""
    out = tmp_path_factory.mktemp("sweep") / "run"
    reproduce_sweep(load_sweep("tiny"), out, progress=False)
    return out, (out / "results.json").read_bytes()


def test_the_tiny_sweep_writes_the_matrix_its_controls_and_the_heatmap(tiny):
    out, raw = tiny
    res = json.loads(raw)
    sweep = load_sweep("tiny")
    labels = [c[0] for c in CONDITIONINGS]
    assert sorted(res["cells"]) == sorted(p.name for p in sweep.pairs)
    for pair in sweep.pairs:
        for label in labels:
            cell = res["cells"][pair.name][label]
            assert cell["verdict"] in ("intended", "confounding", "neither", "mixed")
            assert len(cell["seed_verdicts"]) == len(sweep.seeds)
            assert abs(sum(cell["shares"].values()) - 1) < 1e-9
            assert "other_task" in cell and ("random" in cell) == (label == "GCBC vis")
            seeds = res["per_seed"][pair.name][label]
            assert cell["srg"][0] == pytest.approx(sum(s["decorrelated"]["srg"] for s in seeds) / len(seeds))
        for name in BASELINES:
            assert set(res["baselines"][pair.name][name]) == {"decorrelated", "confounded"}
        # The bot reaches the intended goal first in most rollouts of the decorrelated env.
        assert res["baselines"][pair.name]["bot"]["decorrelated"]["sr_ig"] > 0.8
    text = (out / "results.md").read_text()
    assert "| pair (intended / confounding) |" in text and "red ball / bottom-right-corner" in text
    for name in ("sweep.png", "timings.json", "config.json", "clipt/top_k.md"):
        assert (out / name).stat().st_size > 0, name
    cells = sorted(p.name for p in (out / "pairs" / "key-red" / "cells").iterdir())
    assert cells == ["gcbc-s1.json", "gcbc_mm-s1.json", "rcbc-s1.json"]


def test_two_ray_workers_give_the_same_results_and_cells_resume(tiny, tmp_path):
    _, raw = tiny
    out = tmp_path / "ray"
    reproduce_sweep(load_sweep("tiny", overrides={"workers": 2}), out, progress=False)
    assert (out / "results.json").read_bytes() == raw
    # A finished cell is read back; a missing one is redone, in this process this time.
    cell = out / "pairs" / "thesis-position-balanced" / "cells" / "rcbc-s1.json"
    kept = out / "pairs" / "key-red" / "cells" / "gcbc-s1.json"
    before = kept.stat().st_mtime_ns
    cell.unlink()
    reproduce_sweep(load_sweep("tiny"), out, progress=False)
    assert cell.exists() and kept.stat().st_mtime_ns == before
    assert (out / "results.json").read_bytes() == raw


def test_the_verdict_needs_a_clear_gap_and_a_majority_of_rollouts():
    def summary(ig, cg, n=1000):
        return {"sr_ig": ig, "sr_cg": cg, "srg": ig - cg, "n": n}

    assert seed_verdict(summary(0.8, 0.1), 2.0, 0.5) == "intended"
    assert seed_verdict(summary(0.1, 0.85), 2.0, 0.5) == "confounding"
    assert seed_verdict(summary(0.45, 0.40), 2.0, 0.5) == "neither", "the gap is within noise"
    assert seed_verdict(summary(0.30, 0.05), 2.0, 0.5) == "neither", "a clear gap, but most rollouts reach neither"
    assert seed_verdict(summary(0.6, 0.4, n=10), 2.0, 0.5) == "neither", "too few rollouts for the gap"
    ev = [{"decorrelated": summary(*x), "confounded": {"sr": 1.0}} for x in ((0.8, 0.1), (0.1, 0.8), (0.7, 0.2))]
    c = cell_summary(ev, 2.0, 0.5)
    assert c["seed_verdicts"] == ["intended", "confounding", "intended"] and c["verdict"] == "intended"
    assert c["shares"] == {"intended": 2 / 3, "confounding": 1 / 3, "neither": 0.0}
    assert cell_summary(ev[:2], 2.0, 0.5)["verdict"] == "mixed"


def test_the_default_sweep_covers_what_it_promises():
    pairs = default_pairs()
    assert len(pairs) >= 8
    kinds = {tuple(sorted({a for side in p.declared().sides() for a, _ in side})) for p in pairs}
    assert ("colour", "type") in kinds and ("position", "type") in kinds and ("colour", "position") in kinds
    by_confound: dict = {}
    for p in pairs:
        by_confound.setdefault(p.declared().spec(), set()).add(p.intended)
    # Two type <-> colour pairs, each in both directions.
    assert by_confound["key:red"] == {"type", "colour"} and by_confound["ball:green"] == {"type", "colour"}
    thesis = [p for p in pairs if p.declared().spec() == "red ball:bottom-right-corner"]
    assert len(thesis) == 2 and {len(p.tasks) for p in thesis} == {9, 6}
    assert load_sweep("small").pairs == pairs
    for p in position_inversions():
        intended, _ = p.declared().sides()
        assert dict(intended) == {"position": "bottom-right"}
        assert p.declared().intended_levels(False) == ["Custom-GoToRegionBR-v0"]


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"conditionings": ["GCBC sideways"]}, "conditionings: unknown"),
        (
            {
                "pairs": [
                    {"name": "x", "confound": [["key", "red"]], "intended": "type", "tasks": ["Custom-GoToObjBx-v0"]}
                ]
            },
            "is not in its tasks",
        ),
        ({"pairs": [{"name": "x", "confound": [["key", "red"]], "intended": "size", "tasks": []}]}, "intended must be"),
        (
            {"pairs": [{"name": "x", "confound": [["kye", "red"]], "intended": "type", "tasks": []}]},
            "unknown object type",
        ),
        (
            {
                "pairs": [
                    {
                        "name": "x",
                        "confound": [["key", "red"]],
                        "intended": "type",
                        "tasks": ["BabyAI-GoToLocal-v0", "Custom-GoToObjK-v0"],
                    }
                ]
            },
            "names no fixed goal",
        ),
        ({"workers": 0}, "workers"),
    ],
)
def test_bad_sweeps_are_refused_before_any_stage(overrides, message):
    with pytest.raises(ValueError, match=message):
        load_sweep("tiny", overrides=overrides)
