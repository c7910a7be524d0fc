name: ctu-spot-raw
kind: bag
title: 'ROS 1 bag: one sensor_msgs/Image (640x480 rgb8) from a Spot robot''s hand camera'
collection: ctu-spot-bags
file: raw.bag
url: https://raw.githubusercontent.com/ctu-vras/qoi_image_transport/ecc0df0ef4c336de581b32209aa1cd4f9ccb8439/test/data/raw.bag
sha256: 6e5c471df01b35ec0c6af169956c30822f06394b28696976b7ba039873545c3e
size_bytes: 930600
format: ROS 1 bag v2.0, topic /spot/camera/hand_color/image (sensor_msgs/Image, rgb8), no pose topics
licence: CC0-1.0
attribution: Czech Technical University in Prague (ctu-vras/qoi_image_transport, test/data/raw.bag.license)
homepage: https://github.com/ctu-vras/qoi_image_transport
indoor: false
