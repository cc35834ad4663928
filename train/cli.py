"""``pregrasp train cvae|labels|pretrain|score``: the DVC training stages."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pregrasp.cli.executor_option import add_executor_options, apply_executor_options


def _params(args):
    from pregrasp.params import resolve_params

    return apply_executor_options(resolve_params(args.params, args.profile), args)


def _modes(args) -> tuple:
    return tuple(x for x in args.modes.split(",") if x)


def _only(m: dict) -> str:
    """' of thumb only' where a summary's mean is over fewer than the three generators."""
    return "" if len(m["modes"]) == 3 else f" of {'/'.join(m['modes'])} only"


def _cvae(args) -> int:
    from train.cvae_stage import run_train_cvae

    m = run_train_cvae(_params(args), Path(args.dataset), Path(args.out), params_path=args.params,
                       modes=_modes(args))
    cf = m["completion_feasibility"]
    print(f"train_cvae: {m['grasps']} grasps; completion feasibility{_only(m)} seen {cf['seen']['mean']}, "
          f"unseen {cf['unseen']['mean']} -> {args.out}/metrics.json")
    return 0


def _cvae_eval(args) -> int:
    from pregrasp.io.atomic_write import write_json
    from train.cvae_stage import evaluate_generators

    m = evaluate_generators(_params(args), Path(args.dataset), Path(args.cvae), args.grasps_per_cell,
                            args.max_grasps, params_path=args.params, other_dataset=args.other_dataset,
                            check_override={**{k: True for k in ("refine", "cascade") if getattr(args, k)},
                                            **({"cascade": True, "cascade_second": args.cascade_second}
                                               if args.cascade_second else {}),
                                            **({"latent_scale": args.latent_scale}
                                               if args.latent_scale is not None else {}),
                                            **({"hand_start": False} if args.no_hand_start else {})} or None,
                            splits=tuple(x for x in args.splits.split(",") if x),
                            modes=_modes(args))
    write_json(Path(args.out), m)
    cf = m["completion_feasibility"]
    body = ", ".join(f"{k} {v['mean']}" for k, v in cf.items())
    print(f"cvae-eval: completion feasibility{_only(m)} {body} ({m['eval_s']} s) -> {args.out}")
    return 0


def _labels(args) -> int:
    from train.score_labels import run_score_labels

    m = run_score_labels(_params(args), Path(args.dataset), Path(args.cvae), Path(args.out), params_path=args.params,
                         score_dir=Path(args.score) if args.score else None)
    t = json.loads((Path(args.out) / "timings.json").read_text())
    print(f"score_labels: {m['totals']['labels']} labels in {m['totals']['cells']} cells (mean label "
          f"{m['totals']['mean_label']}); {t['cells_computed']} cells computed, {t['cells_resumed']} resumed, "
          f"{t['labels_per_s']} labels/s -> {args.out}/labels.json")
    return 0


def _pretrain(args) -> int:
    from train.pretrain_stage import run_pretrain

    m = run_pretrain(_params(args), Path(args.dataset), Path(args.out), params_path=args.params)
    body = ", ".join(f"{k} val MSE {v['val_mse']} (mean predictor {v['mean_predictor_mse']})"
                     for k, v in m["layouts"].items())
    print(f"pretrain_encoder: {body} -> {args.out}/metrics.json")
    return 0


def _score(args) -> int:
    from train.score_stage import run_train_score

    params = _params(args)
    if args.for_mining:  # a first round: only the variant the mining round ranks with
        from train.label_mining import MiningConfig

        params["train"]["score"]["variants"] = [MiningConfig.from_dict(params["train"].get("mining")).variant]
    m = run_train_score(params, [Path(d) for d in args.labels], Path(args.pretrain), Path(args.out),
                        params_path=args.params)
    body = "; ".join(f"{k}: MSE {v['mse']}, Spearman {v['spearman']}, AUC {v['roc_auc']}"
                     for k, v in m["variants"].items())
    print(f"train_score: {body} -> {args.out}/metrics.json")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the grasp generators and the score function (DVC stages)")
    s = p.add_subparsers(dest="train_command", required=True)

    def common(q, out_help: str = "output folder"):
        q.add_argument("--params", default="params.yaml")
        q.add_argument("--profile", default=None, help="smoke | paper (default: params.yaml's 'profile')")
        q.add_argument("--out", required=True, help=out_help)

    q = s.add_parser("cvae", help="the three CVAE generators and their completion feasibility")
    common(q)
    q.add_argument("--dataset", default="data/datagen")
    q.add_argument("--modes", default="thumb,index,both",
                   help="comma-separated generators to fit (each seeded as in the full run; others in --out stay)")
    q.set_defaults(func=_cvae)
    q = s.add_parser("cvae-eval", help="completion feasibility of saved generators on a larger draw (to compare them)")
    common(q, "output JSON file")
    q.add_argument("--dataset", default="data/datagen")
    q.add_argument("--cvae", default="data/train/cvae")
    q.add_argument("--grasps-per-cell", type=int, default=3, help="held-out grasps drawn per cell")
    q.add_argument("--max-grasps", type=int, default=120, help="at most this many per split")
    q.add_argument("--splits", default="seen,unseen,seen_novel",
                   help="comma-separated splits to evaluate (each drawn as in the full evaluation)")
    q.add_argument("--modes", default="thumb,index,both",
                   help="comma-separated generators to load and check (the draw is the same whichever)")
    q.add_argument("--other-dataset", action="store_true",
                   help="generators trained on another dataset (compare two chains on this draw; "
                        "the unseen-object split is the clean comparison)")
    q.add_argument("--refine", action="store_true",
                   help="certify the completions with the kinematic refinement on "
                        "(train.completion_check.refine), whatever the generators were trained with")
    q.add_argument("--cascade", action="store_true",
                   help="single-finger conditions completed by the pair generator from the second finger "
                        "their own generator places (train.completion_check.cascade)")
    q.add_argument("--cascade-second", choices=("generator", "opposite"), default=None,
                   help="with the cascade: the second finger from the single-finger generator or a point "
                        "across the object from the given one (train.completion_check.cascade_second)")
    q.add_argument("--latent-scale", type=float, default=None,
                   help="draw the latent samples from N(0, s^2 I) (train.completion_check.latent_scale; "
                        "1: the trained prior)")
    q.add_argument("--no-hand-start", action="store_true",
                   help="generators that decode a hand: leave the decoded hand out of the check's IK starts "
                        "(train.completion_check.hand_start)")
    q.set_defaults(func=_cvae_eval)
    q = s.add_parser("labels", help="score labels from CVAE completions checked in context (resumes)")
    common(q)
    q.add_argument("--dataset", default="data/datagen")
    q.add_argument("--cvae", default="data/train/cvae")
    q.add_argument("--score", default=None,
                   help="a mining round: label where this score function is most confident (train.mining)")
    add_executor_options(q)
    q.set_defaults(func=_labels)
    q = s.add_parser("pretrain", help="pretrain the score encoders (fingertip clearance task)")
    common(q)
    q.add_argument("--dataset", default="data/datagen")
    q.set_defaults(func=_pretrain)
    q = s.add_parser("score", help="the score function, one model per variant")
    common(q)
    q.add_argument("--labels", nargs="+", default=["data/train/labels"],
                   help="label folders (the first round, then any mining rounds)")
    q.add_argument("--for-mining", action="store_true",
                   help="a first round: train only the variant a mining round uses (train.mining.variant)")
    q.add_argument("--pretrain", default="data/train/pretrain")
    q.set_defaults(func=_score)


__all__ = ["register"]
