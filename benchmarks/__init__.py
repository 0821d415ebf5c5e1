"""The smoothjax benchmark (`python -m benchmarks.run`) and its helpers."""
