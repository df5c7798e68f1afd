# A pressure transducer offset step (not a leak; label code 4), with fault=none: from onset_s the
# measured pressure of `chamber` reads offset_pa high (the true pressure is unchanged).
kind: sensor_bias
onset_s: null            # s; null: fault.onset_s if set (the middle of a range), else 18.0
chamber: 1               # 1 | 2
offset_pa: 2.0e5
