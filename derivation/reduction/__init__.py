"""The reduced dynamics S^T M S, S^T M Sdot, S^T E, S^T B (17)-(18), the constraint forces lambda (15) and the
actuation redundancy (21)."""
