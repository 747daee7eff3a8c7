"""The nonholonomic constraints A(q) (9)-(13) and the kinematic matrix S(q) (7)-(8), with the check S^T A^T = 0 (14)."""
