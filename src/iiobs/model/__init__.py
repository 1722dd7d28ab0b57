"""The robot model: URDF checks, the Pinocchio model in joint coordinates, generated chains,
joint friction, the observer's bounds from the model, and identification from a log."""
