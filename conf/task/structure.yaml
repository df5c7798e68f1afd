# Structural fault analysis with faultdiagnosistoolbox (benchmark/tasks/structure.py):
# python -m benchmark task=structure            (the job directory gets structure.md/.json and PNGs)
# python -m benchmark task=structure out=results (also refreshes results/structure.md, isolability.png)
name: structure
