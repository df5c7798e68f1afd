"""An example leakbench method registered from outside the repository (`example_plugin`).

Kept free of imports: leakbench locates this package's `conf/` through its entry point, and
imports `leakbench_plugin_example.detector` only when the method is built.
"""
