"""The paper's published figures (An & Sepehri 2005, Table 2 and text), for side-by-side tables.

Literature data, not configuration: the benchmark never uses these to decide anything.
"""

__all__ = ["FLOW_LPM", "HEALTHY_LEVEL_PA", "TABLE2"]

# (kind, level) -> coefficient (m^3/(s Pa)), its std, change of the p1 and p2 moving averages (Pa)
TABLE2 = {
    ("external_1", "low"): (1.589e-12, 3.787e-13, 1.251e5, 0.121e5),
    ("external_1", "high"): (3.334e-12, 8.419e-13, 2.519e5, 0.345e5),
    ("external_2", "low"): (1.676e-12, 3.457e-13, 0.082e5, 1.323e5),
    ("external_2", "high"): (4.257e-12, 10.760e-13, 0.357e5, 2.949e5),
    ("internal", "low"): (8.854e-12, 32.410e-13, 0.560e5, 0.902e5),
    ("internal", "high"): (11.503e-12, 41.339e-13, 1.091e5, 1.449e5),
}
# Mean leak flows the text gives (L/min); the others are not stated.
FLOW_LPM = {("external_1", "low"): 0.583, ("internal", "low"): 0.825}
HEALTHY_LEVEL_PA = 0.9e5  # the text's healthy moving average ("below about 1.05e5 is normal")
