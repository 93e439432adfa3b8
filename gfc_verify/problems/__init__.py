"""CVXPY models of the paper's optimisation problems (one module per problem)."""
