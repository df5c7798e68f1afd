"""A constant-gain nonlinear observer on the EKF's model as a residual method
(`ObserverDetector`; conf/method/observer.yaml): the detector (`detector`), its gain design
(`design`), its numba kernels (`kernel`) and its streaming form (`stream`)."""
from methods.observer.detector import ObserverDetector

__all__ = ["ObserverDetector"]
