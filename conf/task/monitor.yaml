# On-line monitoring with a fitted detector (benchmark/tasks/monitor.py):
# python -m benchmark task=monitor detector=outputs/.../detector.npz < samples.csv
# python -m benchmark task=monitor detector=outputs/.../detector.npz follow=growing.csv
name: monitor
