"""Research tooling, not installed with the package: run from the repository root, e.g.
`python -m research.breakdown`. Each module uses only the public API of `pgf_mjx`."""
