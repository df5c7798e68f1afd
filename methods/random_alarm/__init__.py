"""The `random` baseline: alarms at the target false-alarm rate, isolates a leak at random."""
from methods.random_alarm.detector import RandomAlarmDetector

__all__ = ["RandomAlarmDetector"]
