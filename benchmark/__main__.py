"""`python -m benchmark`: see `benchmark.cli`. The status line (`benchmark.startup`) comes
first, before the imports of the command line take their second; the process leaves by
`benchmark.shutdown.leave` (its exit handlers, no interpreter teardown)."""
from benchmark.startup import announce

announce()

from benchmark.cli import main  # noqa: E402 - after the status line, on purpose
from benchmark.shutdown import leave  # noqa: E402

if __name__ == "__main__":
    try:
        main()
    except SystemExit as e:
        leave(e.code)
    leave(0)
