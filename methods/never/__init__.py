"""The `never` baseline: a detector that never alarms (every leak missed, no false alarm)."""
from methods.never.detector import NeverDetector

__all__ = ["NeverDetector"]
