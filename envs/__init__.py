"""Data folder, installed as the package ``afford_sim._data.envs`` (afford_sim/resources.py).

Only data lives here; this file makes the folder importable so that editable installs find it.
"""
