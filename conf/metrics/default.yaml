hold_s: 0.5        # an alarm counts once it has held this long (s)
mdl_within_s: 5.0  # minimum detectable leak: detected within this delay (s) ...
mdl_rate: 0.95     # ... in at least this fraction of trials
settle_s: 4.0      # change columns: after-window starts this long after onset (s)
before_s: 10.0     # change columns: before-window is at most this long (s)
