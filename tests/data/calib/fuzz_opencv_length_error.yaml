%YAML:1.0
---
image_width: 1280
image_height: 960
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1100.5, 0., 640.25, 0., 1098.0, 481.75, 0., 0., 0. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   :1.0
---
imaheight       L:1.0
---
image_widt%Y%YAML:1.
