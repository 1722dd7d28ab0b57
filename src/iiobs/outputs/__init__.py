"""What a run leaves for people: figures and the 3D replay page."""
