"""Packaged YAML configurations (embedded defaults)."""
