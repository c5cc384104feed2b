"""Sphere measurement from images (OpenCV is imported only inside this subpackage).

- :mod:`symcal.vision.camera`: the camera file (OpenCV calibration output).
- :mod:`symcal.vision.render`: an exact synthetic renderer, independent of the detector.
- :mod:`symcal.vision.detect`: silhouette detection, sub-pixel edges, robust conic,
  and the exact 3D centre from the silhouette cone.
- :mod:`symcal.vision.measure`: batches of images to CSV, joins with poses, centring.

Takes images and a camera file; gives sphere centres in the camera frame and
measured campaigns. Imports ``measurements`` (the campaign) only; never
``fit``, ``analysis``, ``planning``, ``use``, ``sim`` or ``cli``.
"""
