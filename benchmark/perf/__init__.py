"""Speed, memory and accuracy figures: `python -m benchmark.perf` (see `__main__`), one module
per section with `measure() -> dict`. Scripts that report; nothing here is imported by the
library."""
__all__: list[str] = []
