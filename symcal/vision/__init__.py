"""Sphere measurement from images (OpenCV is imported only inside this subpackage).

- :mod:`symcal.vision.camera`: the camera file (OpenCV calibration output).
- :mod:`symcal.vision.render`: an exact synthetic renderer, independent of the detector.
- :mod:`symcal.vision.detect`: silhouette detection, robust conic, the quality gate,
  and the exact 3D centre from the silhouette cone.
- :mod:`symcal.vision.edges`: the flat-disc rim's sub-pixel edges and the shading test;
  :mod:`symcal.vision.limb`: the limb model of a shaded sphere's rim.
- :mod:`symcal.vision.measure`: batches of images to CSV, joins with poses, centring.
- :mod:`symcal.vision.handeye`: the camera's mount on the flange from board views
  (OpenCV's hand-eye solvers, refined on the corners), with its std and a verdict.
- :mod:`symcal.vision.locate`: sphere centres in the base frame from a few images each.

Takes images and a camera file; gives sphere centres in the camera frame and
measured campaigns. Imports ``measurements`` (the campaign) and ``kinematics``
(the nominal arm of the hand-eye step) only; never
``fit``, ``analysis``, ``planning``, ``use``, ``sim`` or ``cli``.
"""
