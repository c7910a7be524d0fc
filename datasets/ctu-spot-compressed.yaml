name: ctu-spot-compressed
kind: bag
title: 'ROS 1 bag: the same Spot hand-camera frame as sensor_msgs/CompressedImage, format "qoi; rgb8"'
collection: ctu-spot-bags
file: compressed.bag
url: https://raw.githubusercontent.com/ctu-vras/qoi_image_transport/ecc0df0ef4c336de581b32209aa1cd4f9ccb8439/test/data/compressed.bag
sha256: 37471d75e94defe5f9da794fcf4d661601557fb774f8f75f6f697f5b3c08affd
size_bytes: 490731
format: ROS 1 bag v2.0, topic /spot/camera/hand_color/image/qoi (sensor_msgs/CompressedImage, QOI), no pose topics
licence: CC0-1.0
attribution: Czech Technical University in Prague (ctu-vras/qoi_image_transport, test/data/compressed.bag.license)
homepage: https://github.com/ctu-vras/qoi_image_transport
indoor: false
