"""The GMG experiment end to end at the ``tiny`` scale (``nlgoals reproduce gmg``): every stage and
output, resuming, the one-command checks on its outputs, the same ``results.json`` from the same
command twice, and a confound other than key<->red declared once in the config and reaching the
data, the decorrelated env and the scores."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import nlgoals_rs
from nlgoals.eval.gmg import GMGEvalConfig
from nlgoals.eval.phrasings import rewording_touches
from nlgoals.experiments.gmg import BASELINES, ROWS, load_experiment, reproduce_gmg
from nlgoals.rewording import load_split
from nlgoals.train.babyai import GOAL_KINDS, load_checkpoint

# The runs share one worker: the first is reused by two tests.
pytestmark = pytest.mark.xdist_group("gmg-tiny")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """One tiny run and the bytes of its results.json (later tests modify the run's files)."""
    out = tmp_path_factory.mktemp("gmg") / "run"
    reproduce_gmg(load_experiment("tiny"), out, progress=False)
    return out, (out / "results.json").read_bytes()


def raw_config(run_dir) -> dict:
    return json.loads((run_dir / "config.json").read_text())


def test_reproduce_gmg_tiny_runs_every_stage_and_resumes(tiny, tmp_path):
    out, _ = tiny
    exp = load_experiment("tiny")
    text = (out / "results.md").read_text()
    for label, _, _ in ROWS:
        assert f"| {label} |" in text
    for name in BASELINES:
        assert f"| *{name}* |" in text
    assert "random goal |" in text and "another task's goal |" in text and "top-1" in text
    # In both GMG envs of the main level and, over the six tasks, in the training-distribution table.
    assert text.count("| &nbsp;&nbsp;GCBC txt, paraphrased missions |") == 3
    assert "The inversion" in text and "Perception probe" in text
    for name in ("gmg.png", "results.json", "timings.json", "config.json", "clipt/top_k.md", "backbone/backbone.pt"):
        assert (out / name).stat().st_size > 0, name
    assert len(list((out / "clipt").glob("similarity-*.png"))) == 5
    checks_digest = (out / "clipt" / "checks.sha256").read_text().strip()
    assert len(checks_digest) == 64
    res = json.loads((out / "results.json").read_text())
    tasks = res["suite"]["tasks"]
    assert len(tasks) == 6 and res["suite"]["intended"] == ["Custom-GoToObjK-v0", "Custom-GoToColorR-v0"]
    for label, kind, modality in ROWS:
        row = res["rows"][label]
        assert row["seeds"] == exp.seeds and len(row["eval"]) == len(exp.seeds)
        for ev, val, probe in zip(row["eval"], row["validation"], row["probe"], strict=True):
            assert set(ev["tasks"]) == set(tasks) and set(ev["gmg"]) == set(res["suite"]["intended"])
            assert ("random" in ev["controls"]) == (modality == "visual") and "other_task" in ev["controls"]
            # Textual rows are also told their missions paraphrased (thesis Table 4.8's substitutions).
            assert ("paraphrased" in ev["controls"]) == (modality == "textual")
            if modality == "textual":
                para = ev["controls"]["paraphrased_tasks"]
                assert set(para) == set(tasks)
                assert para["Custom-GoToObjK-v0"] == ev["controls"]["paraphrased"]["confounded"]
            else:
                assert "paraphrased_tasks" not in ev["controls"]
            for summary in [*ev["tasks"].values(), ev["gmg"]["Custom-GoToObjK-v0"]["decorrelated"]]:
                assert 0.0 <= summary["sr_ig"] <= 1.0 and abs(sum(summary["ends"].values()) - 1) < 1e-9
            vmod = "reward" if kind == "rcbc" else "visual"
            assert set(val[vmod]) == {*GOAL_KINDS, "goal_gain"}
            assert set(probe["training data"]) == {"agent", "goal"}
            assert set(probe["decorrelated"]) == {"agent", "goal", "confound"}
            assert 0 <= probe["decorrelated"]["goal"]["features"]["cell"] <= 1
    assert set(res["baselines"]) == set(BASELINES)
    assert res["baselines"]["bot"]["tasks"]["Custom-GoToObjK-v0"]["sr"] == 1.0
    assert "timings" not in json.dumps(res)  # times vary run to run; they go to timings.json
    # The textual rows told held-out words: each rewording in every task whose mission it touches.
    intended_missions = {"Custom-GoToObjK-v0": "go to the key", "Custom-GoToColorR-v0": "go to the red object"}
    assert res["word_split"]["sha256"] == load_split("babyai").sha256
    for label in ("GCBC txt", "GCBC-MM txt"):
        for rw in res["rows"][label]["rewordings"]:
            assert list(rw) == exp.rewordings
            assert set(rw["held_out:all"]["tasks"]) == set(tasks)
            assert set(rw["held_out:colour"]["tasks"]) == {t for t in tasks if "Color" in t}
            for name, entry in rw.items():
                for level, (mission, told) in entry["missions"].items():
                    assert told != mission or name == "train_words", (name, level)
                # The GMG test where the rewording touches its mission: every part but the colour
                # touches "go to the key"; colours touch the inversion's "go to the red object".
                missions = {lv: rewording_touches(name, m) for lv, m in intended_missions.items()}
                touched = {lv for lv, t in missions.items() if t}
                if name.startswith("held_out:") and name != "held_out:colour":
                    assert touched == set(intended_missions)
                assert set(entry["gmg_levels"]) == touched, name
                assert ("gmg" in entry) == ("Custom-GoToObjK-v0" in touched)
    assert "rewordings" not in res["rows"]["GCBC vis"] and "held-out words, every part |" in text
    assert "| &nbsp;&nbsp;GCBC-MM txt | held-out colour word | 3 |" in text
    assert set(rw["colour_word:maroon"]["tasks"]) == {"Custom-GoToColorR-v0"}
    assert set(rw["colour_word:indigo"]["tasks"]) == {"Custom-GoToColorB-v0"}
    assert (
        "| &nbsp;&nbsp;GCBC txt | turquoise | ColorB |" in text and "| &nbsp;&nbsp;GCBC txt | rose | ColorR |" in text
    )
    # Augmentation (on in the tiny preset) is in the recorded configs of every stage it reaches.
    assert raw_config(out / "policies" / "gcbc_mm-s1")["text_augment"] == exp.train.text_augment > 0
    assert raw_config(out / "policies" / "gcbc-s1")["text_augment"] == 0.0
    evals = sorted(p.name for p in (out / "eval").glob("*.json"))
    assert len(evals) == len(ROWS) * len(exp.seeds) + 3 * len(exp.seeds) + len(BASELINES) + 2 * len(exp.seeds)
    # Policy checkpoints are self-contained: GCBC carries its CLIPT and backbone.
    _, cfg, raw = load_checkpoint(out / "policies" / "gcbc-s1" / "checkpoint.pt")
    assert cfg.conditioning == "goal" and raw["clipt"]["backbone"]["kind"] == "embedded"
    assert raw["clipt"]["config"]["phase"] == "2p" and set(raw["goal_norm"]) == {"visual", "textual"}
    assert (cfg.policy.encoder, cfg.policy.film, cfg.policy.tile_pixels) == ("tiles", True, cfg.tile_size)
    _, mm_cfg, mm_raw = load_checkpoint(out / "policies" / "gcbc_mm-s2" / "checkpoint.pt")
    assert mm_cfg.conditioning == "multimodal" and mm_raw["clipt"]["config"]["phase"] == "1p"
    _, _, rc_raw = load_checkpoint(out / "policies" / "rcbc-s1" / "checkpoint.pt")
    assert rc_raw["tasks"][0] == "Custom-GoToObjK-v0" and rc_raw["clipt"] is None
    assert (out / "policies" / "rcbc-s1" / "val.csv").read_text().count("\n") == 1 + len(GOAL_KINDS)
    # A second run finds every stage done and writes the same table.
    stamp = {p: p.stat().st_mtime_ns for p in (out / "policies").rglob("checkpoint.pt")}
    stamp[out / "clipt" / "top_k.md"] = (out / "clipt" / "top_k.md").stat().st_mtime_ns
    before = (out / "results.json").read_bytes()
    assert reproduce_gmg(exp, out, progress=False).read_text().split("Stage times")[0] == text.split("Stage times")[0]
    assert (out / "results.json").read_bytes() == before
    assert stamp == {
        p: p.stat().st_mtime_ns for p in [*(out / "policies").rglob("checkpoint.pt"), out / "clipt" / "top_k.md"]
    }
    assert (out / "clipt" / "checks.sha256").read_text().strip() == checks_digest
    # The one-command checks work on the pipeline's outputs.
    from nlgoals.cli import main

    assert (
        main(
            [
                "eval-gmg",
                "--policy",
                str(out / "policies" / "gcbc-s1" / "checkpoint.pt"),
                "--modality",
                "textual",
                "--env",
                "confounded",
                "--rollouts",
                "8",
                "--max-steps",
                "10",
                "--out",
                str(tmp_path / "e.json"),
            ]
        )
        == 0
    )
    e = json.loads((tmp_path / "e.json").read_text())
    assert e["env"] == "confounded" and 0.0 <= e["sr"] <= 1.0
    with pytest.raises(ValueError, match="RCBC policy"):
        main(
            [
                "eval-gmg",
                "--policy",
                str(out / "policies" / "rcbc-s1" / "checkpoint.pt"),
                "--modality",
                "visual",
                "--rollouts",
                "4",
                "--out",
                str(tmp_path / "f.json"),
            ]
        )
    assert (
        main(
            [
                "eval-clipt",
                "--data",
                str(out / "data" / "babyai-play"),
                "--clipt",
                str(out / "clipt" / "2p" / "clipt.pt"),
                "--out",
                str(tmp_path / "c"),
                "--sample",
                "64",
                "--mask",
                "vis_end",
                "--feature-cache",
                str(out / "features"),
            ]
        )
        == 0
    )
    assert (tmp_path / "c" / "similarity.png").stat().st_size > 0 and "top-50" in (
        tmp_path / "c" / "top_k.md"
    ).read_text()
    assert (out / "clipt" / "umap-2p.png").stat().st_size > 0
    assert "| test |" in (out / "clipt" / "task_classifier.md").read_text()
    # Stale outputs are never reused: an evaluation under another protocol is redone ...
    from nlgoals.eval.gmg import evaluate_checkpoint

    saved = tmp_path / "rcbc-confounded.json"
    rcbc = out / "policies" / "rcbc-s1" / "checkpoint.pt"
    evaluate_checkpoint(rcbc, "reward", GMGEvalConfig(confounded=True, num_rollouts=8, max_steps=6), saved)
    again = evaluate_checkpoint(rcbc, "reward", GMGEvalConfig(confounded=True, num_rollouts=8, max_steps=5), saved)
    assert again["config"]["max_steps"] == 5 and json.loads(saved.read_text())["config"]["max_steps"] == 5
    # ... and a policy whose CLIPT changed under it is refused, not silently reused.
    from nlgoals.experiments.gmg import _train_policy

    clipt_path = out / "clipt" / "2p" / "clipt.pt"
    ck = torch.load(clipt_path, weights_only=True)
    ck["clipt"]["temperature"] = ck["clipt"]["temperature"] + 1.0
    torch.save(ck, clipt_path)
    with pytest.raises(ValueError, match="other CLIPT weights"):
        _train_policy(exp, out, "gcbc", 1, out / "data" / "babyai-small", {"2p": clipt_path}, False)


@pytest.fixture(scope="module")
def again(tmp_path_factory):
    """A second tiny run, made by the same command (later tests read it, and a lever adds to it)."""
    out = tmp_path_factory.mktemp("gmg-again") / "run"
    reproduce_gmg(load_experiment("tiny"), out, progress=False)
    return out


def test_the_same_command_twice_gives_the_same_results_json(tiny, again):
    _, first = tiny
    assert (again / "results.json").read_bytes() == first


def test_a_lever_retrains_only_the_policies_on_a_finished_runs_stages(again, tmp_path):
    from nlgoals.experiments.gmg_levers import lever_experiment, run_lever

    lever = tmp_path / "lever.json"
    lever.write_text(json.dumps({"train": {"policy": {"spec_center": True}}, "seeds": [2]}))
    stages = {p: p.stat().st_mtime_ns for p in (again / "clipt").rglob("clipt.pt")}
    result = run_lever(again, lever, tmp_path / "lever", ["gcbc"], progress=False)
    assert stages == {p: p.stat().st_mtime_ns for p in (again / "clipt").rglob("clipt.pt")}
    (entry,) = result["kinds"]["gcbc"]
    assert entry["seed"] == 2 and set(entry) == {"seed", "epoch_loss", "visual", "textual", "eval", "rewordings"}
    assert list(entry["rewordings"]) == load_experiment("tiny").rewordings  # held_out:all is the first
    assert {"sr", "goal_first", "srg", "goal_gain", "held_out_sr", "held_out_goal_first"} <= set(entry["textual"])
    _, cfg, raw = load_checkpoint(tmp_path / "lever" / "policies" / "gcbc-s2" / "checkpoint.pt")
    assert cfg.policy.spec_center and raw["policy"]["spec_mean"].abs().sum() > 0  # centred on its goals
    geo = result["goal_geometry"]["2p"]
    assert geo["visual_centred"]["common"] < geo["visual_raw"]["common"] <= 1 + 1e-6
    assert -1 <= geo["visual_centred"]["between"] <= geo["visual_centred"]["within"] <= 1
    md = (tmp_path / "lever" / "levers.md").read_text()
    assert "| gcbc | textual | held_out_sr |" in md and "| &nbsp;&nbsp;gcbc txt | held-out verb | 6 |" in md
    lever.write_text(json.dumps({"clipt": {"augment": 0.0}}))
    with pytest.raises(ValueError, match="a lever may change only"):
        lever_experiment(again, json.loads(lever.read_text()))


def test_another_confound_reaches_the_data_the_decorrelated_env_and_the_scores(tmp_path):
    exp = load_experiment("tiny", overrides={"confound": [["ball", "green"]], "seeds": [1]})
    out = tmp_path / "ballgreen"
    reproduce_gmg(exp, out, progress=False)
    # The data: every ball green and every green object a ball.
    ds = nlgoals_rs.Dataset(out / "data" / "babyai-small")
    manifest = json.loads((out / "data" / "babyai-small" / "manifest.json").read_text())
    assert manifest["config"]["world"]["babyai"]["confound"] == [["ball", "green"]]
    seen_ball = False
    for i in range(0, len(ds), 7):
        grid = ds[i]["grids"][0]
        objs = grid[np.isin(grid[..., 0], (5, 6, 7))]
        balls = objs[objs[:, 0] == nlgoals_rs.OBJECT_TO_IDX["ball"]]
        greens = objs[objs[:, 1] == nlgoals_rs.COLOR_TO_IDX["green"]]
        assert (balls[:, 1] == nlgoals_rs.COLOR_TO_IDX["green"]).all()
        assert (greens[:, 0] == nlgoals_rs.OBJECT_TO_IDX["ball"]).all()
        seen_ball |= len(balls) > 0
    assert seen_ball
    res = json.loads((out / "results.json").read_text())
    # The GMG test is "go to the ball" (and inverted, "go to the green object").
    assert res["suite"]["intended"] == ["Custom-GoToObjBl-v0", "Custom-GoToColorG-v0"]
    assert res["suite"]["base"]["confound"] == [["ball", "green"]]
    # The scores: the bot's confounding-goal rate in the decorrelated ball env, recomputed here
    # from a plain env (green objects faced before the ball), equals the pipeline's.
    cfg = GMGEvalConfig(**{**res["suite"]["base"], "confound": (("ball", "green"),)})
    seeds = [cfg.start_seed + i for i in range(cfg.num_rollouts)]
    acts, lens, ok, _ = nlgoals_rs.solve_seeds(
        "Custom-GoToObjBl-v0", seeds, confound=[("ball", "green")], decorrelate=True
    )
    assert ok.all()
    ends, confounding = np.cumsum(lens), []
    for i, seed in enumerate(seeds):
        env = nlgoals_rs.make("Custom-GoToObjBl-v0", seed=seed, confound=[("ball", "green")], decorrelate=True)
        grid = env.grid_encoding()
        assert not ((grid[..., 0] == 6) & (grid[..., 1] == 1)).any()  # no green ball
        assert ((grid[..., 1] == 1) & np.isin(grid[..., 0], (5, 7))).any()  # a green non-ball
        hit = False
        for a in acts[ends[i] - lens[i] : ends[i]][:-1]:  # the last step reaches the ball
            env.step(int(a))
            front = env.observation()["image"][3, 5]
            hit |= bool(front[1] == 1 and front[0] in (5, 7))
        confounding.append(hit)
    bot = res["baselines"]["bot"]["gmg"]["Custom-GoToObjBl-v0"]["decorrelated"]
    assert bot["sr_cg"] == pytest.approx(np.mean(confounding))
    assert bot["sr_ig"] == pytest.approx(1 - np.mean(confounding))


def test_reproduce_paraphrase_trains_clipt_on_missions_and_paraphrases_and_scores_both(tmp_path):
    """``nlgoals reproduce paraphrase`` (thesis Fig 4.6) at a reduced tiny scale: paraphrased data,
    CLIPT 1P/2P on each text source, the cross-scored top-k table and the four UMAP plots."""
    from nlgoals.experiments.paraphrase import reproduce_paraphrase

    exp = load_experiment("tiny", overrides={"data": {"play_episodes": 600, "play_val_episodes": 100}})
    out = tmp_path / "para"
    md = reproduce_paraphrase(exp, out, progress=False).read_text()
    res = json.loads((out / "results.json").read_text())
    assert len(res["top_k"]) == 2 * 2 * 2
    for row in res["top_k"].values():
        assert 0 <= row["1"] <= row["5"] <= row["50"] <= 1
    assert "CLIPT-1P on paraphrases, scored with missions" in md and " -> " in md
    for name in ("umap-paraphrase-1p.png", "umap-mission-1p.png", "umap-paraphrase-2p.png", "umap-mission-2p.png"):
        assert (out / name).stat().st_size > 0, name
    ds = nlgoals_rs.Dataset(out / "data" / "babyai-play-paraphrased")
    eps = [ds[i] for i in range(50)]
    assert any(e["paraphrase"] != e["mission"] for e in eps)
    # The backbone was pre-trained on the paraphrases; both CLIPTs share it.
    saved = torch.load(out / "backbone" / "backbone.pt", weights_only=False)
    assert saved["trained_on"]["config"]["text"] == "paraphrase"
    before = (out / "results.json").read_bytes()
    reproduce_paraphrase(exp, out, progress=False)
    assert (out / "results.json").read_bytes() == before
