"""What a user runs: Monte Carlo, statistics, covariance analysis, closed forms and scheme comparison."""
