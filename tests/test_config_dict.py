"""Typed configs from params sections (pregrasp/config_dict.py), and every section of both
profiles of the shipped params.yaml building its config."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from pregrasp.config_dict import config_from_dict
from pregrasp.errors import ManifestError


@dataclass(frozen=True)
class _Cfg:
    steps: int = 3
    gain: float = 1.5
    on: bool = False
    sizes: tuple[int, ...] = (1, 2)
    name: str = "a"


def test_values_are_cast_to_the_field_types():
    c = config_from_dict(_Cfg, {"steps": 7.0, "gain": 2, "on": True, "sizes": [4, 5], "name": "b"}, "x")
    assert c == _Cfg(7, 2.0, True, (4, 5), "b")
    assert isinstance(c.gain, float) and isinstance(c.steps, int) and isinstance(c.sizes, tuple)
    assert config_from_dict(_Cfg, None, "x") == _Cfg()


@pytest.mark.parametrize("d, field", [({"on": "false"}, "sec.on"), ({"gain": "fast"}, "sec.gain"),
                                      ({"gian": 2.0}, "sec")])
def test_bad_values_and_unknown_keys_name_the_field(d, field):
    with pytest.raises(ManifestError) as e:
        config_from_dict(_Cfg, d, "sec")
    assert f"field '{field}'" in str(e.value)


def test_lenient_sections_ignore_keys_that_are_not_fields():
    assert config_from_dict(_Cfg, {"epochs": 20, "steps": 1}, "train.cvae", strict=False) == _Cfg(steps=1)


@pytest.mark.parametrize("profile", ["smoke", "paper"])
def test_every_config_of_the_shipped_params_builds(profile):
    from plan.certification import CertificationConfig
    from plan.closure_prior import ClosurePriorConfig
    from plan.fingertip_world import FingertipConfig
    from plan.grasp_lift import LiftConfig
    from plan.mppi import MppiConfig
    from pregrasp.params import resolve_params
    from pregrasp.paths import repo_root
    from train.completion import CompletionCheck
    from train.cvae import CvaeConfig
    from train.label_mining import MiningConfig
    from train.pointnet2 import EncoderConfig
    from train.score_net import LocalConfig

    p = resolve_params(repo_root() / "params.yaml", profile)
    t, pl = p["train"], p["plan"]
    assert EncoderConfig.from_dict(t["encoder"]).centred is True
    CvaeConfig.from_dict(t["cvae"]), MiningConfig.from_dict(t["mining"])
    CompletionCheck.from_dict(t["completion_check"]), LocalConfig.from_dict(t["score"]["local"])
    assert MppiConfig.from_dict(pl["mppi"]).speed_penalty == 2.0
    FingertipConfig.from_dict(pl["fingertip"]), CertificationConfig.from_dict(pl["certification"])
    ClosurePriorConfig.from_dict(pl["closure_prior"]), LiftConfig.from_dict(pl.get("lift_test"))


def test_the_lift_s_grips_are_checked_naming_the_field():
    from plan.grasp_lift import LiftConfig
    from pregrasp.errors import ManifestError

    assert LiftConfig.from_dict({"squeeze_levels_rad": [0.2]}).squeeze_levels_rad == (0.2,)
    for bad in ([], [0.0], [2.0], ["tight"]):
        with pytest.raises(ManifestError, match="plan.lift_test.squeeze_levels_rad"):
            LiftConfig.from_dict({"squeeze_levels_rad": bad})
