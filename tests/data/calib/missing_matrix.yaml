%YAML:1.0
---
image_width: 640
image_height: 480
