"""The paper's EKF as a residual method (`EKFDetector`; conf/method/ekf.yaml and ekf_paper.yaml):
the detector (`detector`), its numba batch kernel and per-sample filter step (`kernel`, whose
model and input checks the observer and the leak-augmented EKF share) and its streaming form
(`stream`)."""
from methods.ekf.detector import EKFDetector

__all__ = ["EKFDetector"]
