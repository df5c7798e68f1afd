# Each chamber pressure minus its causal moving mean over window_s (leakbench_plugin_example):
# a leak shifts a chamber's pressure faster than its mean follows. A residual method: the
# decision group (decision=ma, cusum, glr) decides on its two channels.
_target_: leakbench_plugin_example.detector.MovingMeanDetector
name: example_plugin
window_s: 2.0   # the moving mean's window (s): one period of the default 0.5 Hz sine
tags:
  kind: residual
  channels: [e1, e2]
  context: [dp_sign]
  streams: true
  supervised: false
  estimates_leak: false
