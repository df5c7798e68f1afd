# A mass carried by the ram, unknown to the detectors (kg, added to the plant's m).
# A number, or [lo, hi]: drawn per trial (uniform) from the trial's fourth seed stream.
kind: mass
mass_kg: 40.0
