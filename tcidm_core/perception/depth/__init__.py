"""Depth: the bundle's relative depth aligned to metres, per-frame cameras, image sampling."""
