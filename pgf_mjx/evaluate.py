"""`python -m pgf_mjx.evaluate`: the methods of Table I on shared starts (the code: `pgf_mjx.eval.evaluate`)."""

from pgf_mjx.eval.evaluate import main

if __name__ == "__main__":
    main()
