"""Benchmarks: ``python scripts/bench.py {rainbow,envs,transport,synthetic,train,gpu} [options]``."""

from sonic_rgc.cli.bench import main

if __name__ == "__main__":
    main()
