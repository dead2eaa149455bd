%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ -500., 0., 320., 0., 500., 240., 0., 0., 1. ]
