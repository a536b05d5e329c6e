"""The command-line options every ensemble benchmark here shares: winds, records, first seed."""

from __future__ import annotations

import argparse


def add_ensemble_args(p: argparse.ArgumentParser, winds: str, records: int, seed0: int) -> None:
    """--winds (m/s, comma separated), --records per wind, --seed0, --blas-threads (read at
    import by blas_threads; declared here for --help)."""
    p.add_argument("--winds", default=winds, help="mean winds, m/s (comma separated)")
    p.add_argument("--records", type=int, default=records, help="records per wind")
    p.add_argument("--seed0", type=int, default=seed0, help="seed of the first record")
    p.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")


def parse_ensemble(
    p: argparse.ArgumentParser, args: argparse.Namespace, min_records: int = 1
) -> list[float]:
    """The winds (m/s); a one-line usage error for winds that are not numbers or too few
    records."""
    try:
        winds = [float(w) for w in args.winds.split(",")]
    except ValueError:
        p.error(f"--winds must be numbers separated by commas, got {args.winds!r}")
    if args.records < min_records:
        p.error(f"--records must be >= {min_records}")
    return winds
