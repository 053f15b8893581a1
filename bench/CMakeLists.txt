# Benchmarks: each prints key=value lines.
