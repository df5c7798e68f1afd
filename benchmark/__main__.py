"""`python -m benchmark`: see `benchmark.cli`. The status line (`benchmark.startup`) comes
first, before the imports of the command line take their second."""
from benchmark.startup import announce

announce()

from benchmark.cli import main  # noqa: E402 - after the status line, on purpose

if __name__ == "__main__":
    main()
