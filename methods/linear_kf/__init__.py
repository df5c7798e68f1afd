"""A linear Kalman filter on the linearised actuator as a residual method (`LinearKFDetector`;
conf/method/linear_kf.yaml): the detector (`detector`), the linearisation with python-control
(`model`, shared with the observer's gain design), the numba kernels (`kernel`) and the
streaming form (`stream`)."""
from methods.linear_kf.detector import LinearKFDetector

__all__ = ["LinearKFDetector"]
