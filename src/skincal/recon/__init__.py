"""From pixels to 3D: lift detections onto the depth with normals, register the views, fuse
their taxels, check the depth scale, and project a calibration back into its views."""
