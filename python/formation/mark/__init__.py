"""The artificial identity mark (paper section IV): generator, detection helpers, evaluation.

- ``formation.mark.generate``: texture PNG, true-scale PDF and JSON sidecar.
- ``formation.mark.evaluate``: accuracy and speed on rendered scenes, AprilTag alongside.
- ``formation.mark.cli``: ``formation mark generate | detect | evaluate``.

The detector itself is C++: ``formation_cpp.MarkDetector(camera, spec).detect(image)``.
"""
