"""Simulated sensors: the RGB-D scanner that renders a scene in MuJoCo and back-projects it."""
