"""``spraysolver bench``: throughput benchmarks of the gas step, the parcel step, the coupled
step and a small run's start-up.

``common`` holds what every workload shares (the result record, exit codes, the timing
rules, machine information); ``workloads`` the gas, parcel and start-up workloads, their
registry ``WORKLOADS`` and the entry point ``run_benchmarks``; ``coupled`` the coupled step
of ``spray-jet-2d``. Imports go one way: ``workloads`` -> ``coupled`` -> ``common``.
"""
