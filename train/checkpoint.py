"""Loading a trained model for inference: one call, clear errors.

Every module here saves its hyperparameters with ``kind`` (what it is) and ``params_hash`` (of
the parameters it was trained with). :func:`load_model` refuses a file that is missing, is not a
checkpoint, holds another kind of model, or (when ``expect_hash`` is given) comes from another
parameter set, with a one-line :class:`~pregrasp.errors.StageError` naming the file.
"""

from __future__ import annotations

from pathlib import Path

import torch

from pregrasp.errors import StageError


def _classes() -> dict:
    from train.lit_cvae import LitCvae
    from train.lit_pretrain import LitPretrain
    from train.lit_score import LitScore

    return {"cvae": LitCvae, "pretrain": LitPretrain, "score": LitScore}


def load_model(path: str | Path, kind: str | None = None, expect_hash: str | None = None):
    """The LightningModule saved at ``path``, in eval mode on the CPU."""
    path = Path(path)
    if not path.is_file():
        raise StageError("checkpoint not found (run the training stage first)", path=path)
    try:
        ck = torch.load(path, map_location="cpu", weights_only=False)
        hp = ck["hyper_parameters"]
        got = hp["kind"]
    except Exception as exc:  # noqa: BLE001 - any unreadable file is reported the same way
        raise StageError(f"not a readable checkpoint ({type(exc).__name__})", path=path) from None
    classes = _classes()
    if got not in classes or (kind is not None and got != kind):
        raise StageError(f"holds a '{got}' model, expected '{kind or '/'.join(classes)}'", path=path,
                         field="hyper_parameters.kind")
    if expect_hash is not None and hp.get("params_hash") != expect_hash:
        raise StageError(f"trained with parameters {hp.get('params_hash')}, expected {expect_hash} "
                         "(retrain, or use the params it was made with)", path=path, field="params_hash")
    model = classes[got](**hp)
    try:
        model.load_state_dict(ck["state_dict"])
    except Exception as exc:  # noqa: BLE001
        raise StageError(f"weights do not fit the model ({type(exc).__name__})", path=path) from None
    return model.eval()
