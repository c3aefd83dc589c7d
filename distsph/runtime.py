"""Warp start-up in one place: quiet logs, one kernel cache per run."""

from __future__ import annotations

import logging
import os


def init_warp():
    """Import and initialise Warp with warnings only; returns the module."""
    import warp as wp

    wp.config.log_level = logging.WARNING
    if os.environ.get("WARP_CACHE_PATH"):
        wp.config.kernel_cache_dir = os.environ["WARP_CACHE_PATH"]
    wp.init()
    return wp
