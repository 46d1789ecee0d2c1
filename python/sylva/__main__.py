from sylva.cli import main

# Guarded: Dask's worker processes (multiprocessing spawn) import the main module again.
if __name__ == "__main__":
    raise SystemExit(main())
