"""Shipped data, mapped from the checkout's top-level folders by ``pyproject.toml``.

``afford_sim._data.descriptors`` is ``descriptors/`` and ``afford_sim._data.envs`` is ``envs/``
(``[tool.setuptools.package-dir]``): a wheel carries them as package data, an editable install
finds them in the checkout. Look them up through :mod:`afford_sim.resources`, never by path.
"""
