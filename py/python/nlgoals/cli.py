"""The ``nlgoals`` command line: one subcommand per job."""

from __future__ import annotations

import argparse
from collections.abc import Sequence


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(prog="nlgoals", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    from nlgoals import demo

    demo.add_arguments(sub.add_parser("demo", help=demo.__doc__.splitlines()[0], description=demo.__doc__))
    from nlgoals import checkpoint

    checkpoint.add_arguments(
        sub.add_parser(
            "convert-checkpoint",
            help="rewrite a checkpoint from before safe loading (once, for a file you trust)",
            description=checkpoint.__doc__,
        )
    )
    from nlgoals.train import babyai as train_babyai

    train_babyai.add_arguments(
        sub.add_parser(
            "train-policy",
            aliases=["train-rcbc"],
            help="behaviour-clone an RCBC, GCBC or multimodal GCBC policy on a dataset",
            description=train_babyai.__doc__,
        )
    )
    from nlgoals.train import backbone as train_backbone

    train_backbone.add_arguments(
        sub.add_parser(
            "pretrain-backbone",
            help="pre-train the embedded image+text backbone on a babyai-play dataset",
            description=train_backbone.__doc__,
        )
    )
    from nlgoals.train import clipt as train_clipt

    train_clipt.add_arguments(
        sub.add_parser("train-clipt", help="train CLIPT (one phase) on a play dataset", description=train_clipt.__doc__)
    )
    from nlgoals.eval import clipt as eval_clipt

    eval_clipt.add_arguments(
        sub.add_parser(
            "eval-clipt", help="CLIPT top-k, similarity matrix, UMAP, task classifier", description=eval_clipt.__doc__
        )
    )
    from nlgoals.eval import gmg as eval_gmg

    eval_gmg.add_arguments(
        sub.add_parser("eval-gmg", help="the goal-misgeneralization test of one policy", description=eval_gmg.__doc__)
    )
    from nlgoals.train import tabletop as train_tabletop

    train_tabletop.add_arguments(
        sub.add_parser(
            "train-tabletop",
            help="train GCBC (DLML actor, visual goals) on tabletop play data",
            description=train_tabletop.__doc__,
        )
    )
    from nlgoals.data import calvin_export

    calvin_export.add_arguments(
        sub.add_parser(
            "export-calvin",
            help="write a tabletop dataset in CALVIN's on-disk layout (training/, validation/)",
            description=calvin_export.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
    )
    from nlgoals.data import minari_format

    minari_format.add_arguments(
        sub.add_parser(
            "export-minari",
            help="write a BabyAI dataset as Minari datasets, one per level (minari.load_dataset reads them)",
            description=minari_format.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
    )
    minari_format.add_import_arguments(
        sub.add_parser(
            "import-minari",
            help="rebuild a BabyAI dataset from the Minari datasets export-minari wrote",
            description=minari_format.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
    )
    evaluate = sub.add_parser("eval", help="evaluate a trained policy").add_subparsers(dest="protocol", required=True)
    from nlgoals.eval import tabletop as eval_tabletop

    eval_tabletop.add_arguments(
        evaluate.add_parser(
            "tabletop",
            help="single-task success per task (thesis Table 4.4), or 5-task chains",
            description=eval_tabletop.__doc__,
        )
    )
    reproduce = sub.add_parser("reproduce", help="run a whole experiment of the thesis").add_subparsers(
        dest="experiment", required=True
    )
    from nlgoals.experiments import gmg

    gmg.add_arguments(
        reproduce.add_parser("gmg", help="the BabyAI goal-misgeneralization experiment", description=gmg.__doc__)
    )
    from nlgoals.experiments import tabletop

    tabletop.add_arguments(
        reproduce.add_parser("tabletop", help="the tabletop (CALVIN) GCBC experiment", description=tabletop.__doc__)
    )
    from nlgoals.experiments import gmg_levers

    gmg_levers.add_arguments(
        reproduce.add_parser(
            "gmg-lever", help="one policy lever on a finished GMG run's stages", description=gmg_levers.__doc__
        )
    )
    from nlgoals.experiments import gmg_sweep

    gmg_sweep.add_arguments(
        reproduce.add_parser(
            "gmg-sweep",
            help="which attribute each policy learns, per confounded pair and conditioning",
            description=gmg_sweep.__doc__,
        )
    )
    from nlgoals.experiments import paraphrase

    paraphrase.add_arguments(
        reproduce.add_parser(
            "paraphrase", help="CLIPT on paraphrased BabyAI instructions (Fig 4.6)", description=paraphrase.__doc__
        )
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = build_parser().parse_args(argv)
    return int(args.run(args) or 0)
