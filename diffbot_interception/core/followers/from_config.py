"""The packed parameter vector of a path follower from a run's configuration.

``rpp.*``, ``graceful.*`` and ``mppi.*`` (core.spec, Nav2's names) are the rows of the
followers' tables (:mod:`.tables`, :mod:`.mppi_params`); this packs the section of
``controller.name`` with the follower's own cross-checks.  numba is imported only for the
follower asked for.
"""
from __future__ import annotations

import numpy as np

from diffbot_interception.core.config_gen import field_name
from diffbot_interception.core.spec import FOLLOWERS


def _packer(name: str):
    if name == 'rpp':
        from diffbot_interception.core.followers.rpp import TABLE, pack_rpp
        return TABLE, pack_rpp
    if name == 'graceful':
        from diffbot_interception.core.followers.graceful import TABLE, pack_graceful
        return TABLE, pack_graceful
    from diffbot_interception.core.followers.mppi_params import TABLE, pack_mppi
    return TABLE, pack_mppi


def follower_params(cfg, name: str | None = None) -> np.ndarray:
    """The vector (rp, gp or mp) of follower ``name`` (default ``cfg.controller.name``)."""
    name = name or cfg.controller.name
    if name not in FOLLOWERS:
        raise ValueError(f'controller.name={name!r} is not a path follower; followers: '
                         f'{", ".join(FOLLOWERS)}')
    table, pack = _packer(name)
    section = getattr(cfg, name)
    return pack({p.name: getattr(section, field_name(f'{name}.{p.name}')) for p in table})
