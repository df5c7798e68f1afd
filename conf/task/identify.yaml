# Parameter identification from a healthy recording (benchmark/tasks/identify.py):
# python -m benchmark task=identify data=REC.csv plant=paper_stable out=PLANT.yaml
name: identify
