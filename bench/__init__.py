"""quadsweep's benchmarks and the tools that record and render their results: run each as
``python -m bench.NAME`` from the checkout's root."""
