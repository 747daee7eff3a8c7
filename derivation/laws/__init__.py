"""The kinematic tracking laws: the paper's (25)-(46), the flat law, the look-ahead law, and their zero dynamics."""
