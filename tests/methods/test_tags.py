"""Every method YAML's declared capabilities (`tags:`) agree with its class, so the registry
(conf/method/*.yaml) can be read without importing any method."""
from pathlib import Path

import pytest
import yaml
from hydra.utils import get_class

from methods.base import ResidualDetector

CONF = Path(__file__).resolve().parents[2] / "conf" / "method"
YAMLS = sorted(CONF.glob("*.yaml"))
KEYS = {"kind", "channels", "context", "streams", "supervised", "estimates_leak"}


def _load(path):
    cfg = yaml.safe_load(path.read_text()) or {}
    return cfg, get_class(cfg["_target_"])


@pytest.mark.parametrize("path", YAMLS, ids=[p.stem for p in YAMLS])
def test_tags_have_the_schema(path):
    cfg, _ = _load(path)
    tags = cfg["tags"]
    assert set(tags) == KEYS
    assert tags["kind"] in ("residual", "scorer")
    assert isinstance(tags["channels"], list) and tags["channels"]
    assert all(isinstance(c, str) for c in tags["channels"] + tags["context"])
    for key in ("streams", "supervised", "estimates_leak"):
        assert isinstance(tags[key], bool), key


@pytest.mark.parametrize("path", YAMLS, ids=[p.stem for p in YAMLS])
def test_tags_agree_with_the_class(path):
    cfg, cls = _load(path)
    tags = cfg["tags"]
    assert (tags["kind"] == "residual") == issubclass(cls, ResidualDetector)
    assert tuple(tags["context"]) == tuple(getattr(cls, "context_provided", ()))
    assert tags["streams"] == (getattr(cls, "stream_step", None) is not None)
    assert tags["streams"] == callable(getattr(cls, "stream_state", None))
    assert tags["supervised"] == bool(cls.supervised)


def test_a_residual_method_provides_dp_sign_and_two_pressure_channels():
    for path in YAMLS:
        cfg, _ = _load(path)
        if cfg["tags"]["kind"] == "residual":
            assert "dp_sign" in cfg["tags"]["context"], path.stem
            assert cfg["tags"]["channels"] == ["e1", "e2"], path.stem
