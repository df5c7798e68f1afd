# Open loop: the valve input is the `signal` group's (the paper's test).
kind: open
