import sys

from .cli import main

if __name__ == "__main__":  # not again in the worker processes a Dask sweep spawns
    sys.exit(main())
