"""``params.yaml: train``: the training stages' settings, checked, with the hash each model
records (a checkpoint made with other settings is refused by :func:`train.checkpoint.load_model`)."""

from __future__ import annotations

from pregrasp.errors import ManifestError
from pregrasp.io.content_hash import params_hash

REQUIRED = {"seed": int, "cloud_points": int, "encoder": dict, "cvae": dict, "labels": dict, "pretrain": dict,
            "score": dict}


def train_section(params: dict, params_path=None) -> dict:
    """``params['train']`` after a type check of its top-level keys (ManifestError naming the field)."""
    tc = params.get("train")
    if not isinstance(tc, dict):
        raise ManifestError("expected a 'train' mapping", path=params_path, field="train")
    for k, t in REQUIRED.items():
        if not isinstance(tc.get(k), t) or isinstance(tc.get(k), bool):
            raise ManifestError(f"expected {t.__name__}, got {tc.get(k)!r}", path=params_path, field=f"train.{k}")
    return tc


SAMPLING_ONLY = ("latent_scale",)
"""``train.completion_check`` keys that change how a generator's samples are drawn and nothing it
was fitted with: the generators' own hash leaves them out (so setting one does not refuse the
saved generators), the labels' hash keeps them."""


RUN_ONLY = {"score": ("variants",)}
"""``train`` section keys that say what one run fits and nothing about how each model is fitted:
the models' hash leaves them out (see :func:`stage_hash`)."""


def stage_hash(params: dict, *sections: str, upstream: str | None = None) -> str:
    """Hash of ``train.seed``, ``train.cloud_points``, ``train.encoder`` and the named
    ``train`` sections, plus the hash of what the stage consumed (``upstream``). The stages that
    certify completions (``cvae``, ``labels``) also hash ``train.completion_check`` when set
    (the generators' without :data:`SAMPLING_ONLY`). ``train.score.variants`` is left out: it
    says which variants a run fits, and each variant is fitted the same whichever others are
    (seeded by its place in :data:`train.score_net.VARIANTS`), so a score fitted alone (``train
    score --for-mining``) loads with the params that list all of them."""
    tc = params["train"]
    check = tc.get("completion_check")
    if check is not None and "labels" not in sections:
        check = {k: v for k, v in check.items() if k not in SAMPLING_ONLY} or None
    extra = {"completion_check": check} if check is not None and ({"cvae", "labels"} & set(sections)) else {}
    return params_hash({"seed": tc["seed"], "cloud_points": tc["cloud_points"], "encoder": tc["encoder"],
                        **{s: {k: v for k, v in tc[s].items() if k not in RUN_ONLY.get(s, ())} for s in sections},
                        **extra, "upstream": upstream})
