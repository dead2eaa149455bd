%YAML:1.0
---
image_width: [ 640
camera_matrix: {{{
