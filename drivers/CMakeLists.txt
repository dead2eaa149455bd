# drivers: camera frame sources (drivers/camera) and cell I/O (drivers/io).
# The frame-source and Modbus/GPIO issues add their targets here.
