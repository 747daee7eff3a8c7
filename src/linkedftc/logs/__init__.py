"""Recorded runs in and out: ROS 2 bags (MCAP) written from a run, and the offline diagnosis of a
recorded run (a bag, a CSV or a run folder) by the scheme's monitor."""
