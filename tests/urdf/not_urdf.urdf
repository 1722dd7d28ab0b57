<?xml version="1.0"?>
<!-- an SDF file saved as .urdf -->
<sdf version="1.6"><model name="m"/></sdf>
