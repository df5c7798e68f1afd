# The paper's sensors: ram position (encoder) and the two chamber pressures. Every detector
# reads these and nothing else.
supply_pressure: false  # true adds a supply-pressure transducer (sensors=supply_pressure)
