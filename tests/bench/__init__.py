"""Benchmarks: ``python -m tests.bench [NAME ...]`` runs every ``bench_*.py`` module's
``main()``. They print figures (and a peer's figure from the same run where one
exists); nothing here asserts a time."""

# packscan's thread settings take effect only before numpy loads: measured as the CLI
# and the daemon's measurement processes run
import packscan  # noqa: E402,F401

