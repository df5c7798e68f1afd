"""Structured residuals from the actuator's MSO sets with a fault-signature-matrix decision
(`ResidualBankDetector`; conf/method/residual_bank.yaml): the detector (`detector`), the MSO
sets and their signature matrix (`signature`), the numba kernels of the generator and of the
test (`kernel`), and the test's calibration and streaming steps (`rule`)."""
from methods.residual_bank.detector import ResidualBankDetector

__all__ = ["ResidualBankDetector"]
