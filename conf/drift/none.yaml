# Constant oil properties within a trial.
kind: none
