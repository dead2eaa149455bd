%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 2
   cols: 2
   dt: d
   data: [ 500., 0., 0., 500. ]
