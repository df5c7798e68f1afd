"""A supervised sliding-window MLP, a scorer with its own calibrated alarm (`MLPDetector`;
conf/method/mlp.yaml): the detector (`detector`), its window layout and features (`features`)
and its torch network and training (`network`). It has no streaming form."""
from methods.mlp.detector import MLPDetector

__all__ = ["MLPDetector"]
