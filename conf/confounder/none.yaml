# No non-leak fault.
kind: none
