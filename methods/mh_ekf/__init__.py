"""The multiple-hypothesis bank of augmented EKFs, a scorer with its own likelihood-ratio rule
(`MHEKFDetector`; conf/method/mh_ekf.yaml): one filter per fault hypothesis (`model`), the
bank's numba batch kernel and per-sample step (`kernel`), its rule (`rule`), its streaming form
(`stream`) and the detector (`detector`)."""
from methods.mh_ekf.detector import MHEKFDetector

__all__ = ["MHEKFDetector"]
