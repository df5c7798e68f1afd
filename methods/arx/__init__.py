"""ARX models of the chamber pressures as a residual method (`ARXDetector`;
conf/method/arx.yaml): the detector (`detector`), the least-squares identification
(`identify`), the numba one-step prediction (`kernel`) and the streaming form (`stream`)."""
from methods.arx.detector import ARXDetector

__all__ = ["ARXDetector"]
