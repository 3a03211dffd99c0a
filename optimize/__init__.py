"""Gradient-based design of alignment schemes on top of aligncore (aligncore never imports it)."""
