"""The study's pygame screens: questionnaire, experimenter console, calibration prompts.

pygame is imported only when a window is opened, so importing this package
needs no display. The pure logic (:mod:`study.ui.ratings`,
:class:`study.ui.calibration_screen.AcceptPromptState`) is usable without pygame.
"""
