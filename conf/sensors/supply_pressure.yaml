# The paper's three sensors and a supply-pressure transducer at the valve's supply port: a
# measured ps_pa channel (Pa) with the chamber transducers' noise (noise.pressure_sigma_pa)
# from a noise stream of its own, so the other channels stay bit-identical. The structural
# analysis (task=structure) names it the sensor that isolates a supply drop within one stroke.
# It appears in Measurements.ps_pa, in task=export's table and in task=monitor's CSV; no
# detector of this repository reads it yet.
supply_pressure: true
