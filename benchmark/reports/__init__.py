"""Scripts that regenerate the committed tables and figures of results/ (one module each,
`python -m benchmark.reports.<name>`). Nothing in the library imports them, except the
literature figures of `paper` and the sweep tables the sweeps' callbacks name."""
