"""Scenario TOML files shipped with iiobs (installed as iiobs.scenarios package data)."""
