<?xml version="1.0"?>
<opencv_storage>
<!-- the same camera as distorted.yaml, written by OpenCV 4.6's cv::FileStorage -->
<image_width>1280</image_width>
<image_height>960</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    1.1005000000000000e+03 0. 6.4025000000000000e+02 0. 1098.
    4.8175000000000000e+02 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>1</rows>
  <cols>5</cols>
  <dt>d</dt>
  <data>
    -2.0999999999999999e-01 8.0000000000000002e-02
    1.1999999999999999e-03 -6.9999999999999999e-04
    -1.4999999999999999e-02</data></distortion_coefficients>
</opencv_storage>
