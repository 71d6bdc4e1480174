%YAML:1.0
---
# Example camera-to-base transform (the default of `softwrist track` and `softwrist render`).
# camera_T_base maps points in the wrist base frame to the camera frame: p_cam = T p_base [m].
# Base frame (docs/model.md 1-2): origin at the base disc centre, z along the straight backbone,
# +x ulnar, +y flexion. Camera frame (OpenCV): +x right, +y down, +z along the optical axis.
#
# ASSUMPTION (a chosen example, not a measured rig): the camera looks from the side, from the
# ulnar-flexion diagonal (azimuth 45 deg from +x) and 30 deg above the base plane (towards the
# hand), at the centre of the straight-pose tip marker (see marker_hand.yaml) from 0.3 m. The
# backbone points up in the image. Why this view: no bending direction is then purely along the
# line of sight, so alpha is observable for every gamma (all four paper motions, 0 -> 35 deg at
# gamma = 0, 90, 180, 270 deg, stay in view with the marker tilted by at most 35 deg), and the
# elevation keeps the small inward bias of detected corners from turning into an alpha error.
# For a real rig, calibrate it (average a fixed base marker over many frames:
# softwrist.hardware.aruco.BaseMarkerEstimator) and replace this matrix.
camera_T_base: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [ -0.707106781187, 0.707106781187, 0.000000000000, 0.000000000000,
           0.353553390593, 0.353553390593, -0.866025403784, 0.080932667397,
           -0.612372435696, -0.612372435696, -0.500000000000, 0.369820508076,
           0.0, 0.0, 0.0, 1.0 ]
