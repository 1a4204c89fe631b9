"""The artificial identity mark (paper section IV): generator, detection helpers, evaluation.

- ``formation.mark.generate``: texture PNG, true-scale PDF and JSON sidecar.
- ``formation.mark.evaluate``: accuracy and speed on rendered scenes, AprilTag alongside.
- ``formation.mark.cli``: ``formation mark generate | detect | evaluate``.

The detector itself is C++: ``formation_cpp.MarkDetector(camera, spec).detect(image)``.
"""

#: Below this ``Detection.azimuth_margin`` another part of the mark's azimuth pattern fits
#: about as well: use the read for ID, distance and bearing, not azimuth (far marks;
#: docs/mark.md, section 7). The robot app's ``follower.min_azimuth_margin`` defaults to it.
AZIMUTH_MARGIN_MIN = 0.05
