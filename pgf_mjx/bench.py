"""`python -m pgf_mjx.bench`: env-steps/s of the PGF env against the physics-only floor (the code: `pgf_mjx.eval.bench`)."""

from pgf_mjx.eval.bench import main

if __name__ == "__main__":
    main()
