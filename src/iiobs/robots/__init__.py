"""URDF files shipped with iiobs (installed as the iiobs.robots package data)."""
