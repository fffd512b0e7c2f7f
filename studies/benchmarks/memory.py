"""Peak memory of a benchmark process, shared by the benchmark scripts."""

import resource


def peak_mem_mb() -> float:
    """This process's resident-memory high-water mark so far, in MiB (``ru_maxrss``, KiB on
    Linux): Python, the libraries and the data together."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
