# No external load: the paper's unloaded ram (datasets.conditions.Load).
kind: none
