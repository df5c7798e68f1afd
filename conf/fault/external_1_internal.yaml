# simultaneous leaks: external_1 (as conf/fault/external_1.yaml) and an internal leak of Table 2's
# low internal coefficient (conf/fault/internal.yaml levels.low), from the same onset. The trial's
# kind and label are external_1 (a tie goes to the leak listed first); sweep=robustness scores it.
# with_internal is a key of any external leak (`fault=external_2 +fault.with_internal=K`); the
# leak YAMLs leave it out, so their jobs' configs (and config hashes) are as they were.
defaults:
  - external_1
  - _self_
with_internal: 8.854e-12 # m^3/(s Pa): the internal leak, with this leak's onset (a range: one
                         # draw for both), profile, ramp and law; null: none
