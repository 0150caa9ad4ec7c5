"""Evaluation: the methods of Table I on shared starts, the PID evaluation, statistics, the benchmark
and the MJX-against-MuJoCo-C check. Imports the layers below it."""
