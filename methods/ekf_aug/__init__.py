"""The leak-augmented EKF, a scorer with its own z-score rule (`EKFAugDetector`;
conf/method/ekf_aug.yaml): the detector (`detector`), its numba batch kernel and per-sample
filter step on the EKF's model (`kernel`) and its streaming form (`stream`)."""
from methods.ekf_aug.detector import EKFAugDetector

__all__ = ["EKFAugDetector"]
