"""Converters between C-B robots and other robot descriptions (URDF)."""
