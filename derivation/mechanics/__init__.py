"""The chain's mechanics from first principles: the Lagrangian M(q), E(q, qdot) and B(q) (15)-(16)."""
