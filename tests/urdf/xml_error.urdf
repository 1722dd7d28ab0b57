<?xml version="1.0"?>
<!-- malformed XML: an unclosed element -->
<robot name="broken">
  <link name="base">
</robot>
